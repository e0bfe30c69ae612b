//! PNG encoding that keeps shipped pictures small: an opaque picture is written with a
//! palette of its 256 most frequent colours, every other colour (anti-aliased edges, blends)
//! drawn in the nearest of them, with the encoder's best compression. A picture of at most
//! 256 colours is exact.

use std::collections::HashMap;

use tiny_skia::Pixmap;

use crate::VizError;

fn err(e: impl std::fmt::Display) -> VizError {
    VizError::Encode(e.to_string())
}

/// The PNG bytes of `pixmap`.
pub(crate) fn png(pixmap: &Pixmap) -> Result<Vec<u8>, VizError> {
    let opaque = pixmap.pixels().iter().all(|p| p.alpha() == 255);
    if !opaque {
        return pixmap.encode_png().map_err(err);
    }
    // Opaque: premultiplied and plain colours are the same, alpha is dropped.
    let rgb: Vec<u8> = pixmap
        .data()
        .chunks_exact(4)
        .flat_map(|p| [p[0], p[1], p[2]])
        .collect();
    let (palette, indexed) = quantize(&rgb);
    let mut out = Vec::new();
    {
        let mut encoder = png::Encoder::new(&mut out, pixmap.width(), pixmap.height());
        encoder.set_depth(png::BitDepth::Eight);
        encoder.set_compression(png::Compression::High);
        encoder.set_color(png::ColorType::Indexed);
        encoder.set_palette(palette.concat());
        encoder
            .write_header()
            .map_err(err)?
            .write_image_data(&indexed)
            .map_err(err)?;
    }
    Ok(out)
}

/// The palette (the most frequent colours, at most 256) and each pixel's index in it.
fn quantize(rgb: &[u8]) -> (Vec<[u8; 3]>, Vec<u8>) {
    let mut counts: HashMap<[u8; 3], u32> = HashMap::new();
    for c in rgb.chunks_exact(3) {
        *counts.entry([c[0], c[1], c[2]]).or_default() += 1;
    }
    let mut by_count: Vec<([u8; 3], u32)> = counts.into_iter().collect();
    // Most frequent first; ties by colour, so the same picture gives the same file.
    by_count.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    let palette: Vec<[u8; 3]> = by_count.iter().take(256).map(|c| c.0).collect();
    let mut index: HashMap<[u8; 3], u8> = HashMap::new();
    for (i, c) in palette.iter().enumerate() {
        index.insert(*c, i as u8);
    }
    let nearest = |c: [u8; 3]| -> u8 {
        let d = |p: &[u8; 3]| -> i32 {
            (0..3)
                .map(|k| (i32::from(p[k]) - i32::from(c[k])).pow(2))
                .sum()
        };
        let best = palette.iter().enumerate().min_by_key(|(_, p)| d(p));
        best.map_or(0, |(i, _)| i as u8)
    };
    let indexed = rgb
        .chunks_exact(3)
        .map(|c| {
            let c = [c[0], c[1], c[2]];
            *index.entry(c).or_insert_with(|| nearest(c))
        })
        .collect();
    (palette, indexed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn opaque_pictures_decode_to_the_same_pixels() {
        let mut few = Pixmap::new(40, 30).unwrap();
        few.fill(tiny_skia::Color::from_rgba8(10, 20, 30, 255));
        // 300 rare colours (one pixel each) over a white ground: the ground stays exact,
        // a rare colour becomes the nearest frequent one.
        let mut many = Pixmap::new(300, 4).unwrap();
        many.fill(tiny_skia::Color::WHITE);
        for (i, p) in many.data_mut().chunks_exact_mut(4).take(300).enumerate() {
            p.copy_from_slice(&[(i % 256) as u8, 200, (i / 256) as u8, 255]);
        }
        let back = Pixmap::decode_png(&png(&few).unwrap()).unwrap();
        assert_eq!(back.data(), few.data(), "256 colours or fewer: exact");
        let back = Pixmap::decode_png(&png(&many).unwrap()).unwrap();
        assert_eq!((back.width(), back.height()), (300, 4));
        assert_eq!(
            &back.data()[300 * 4..],
            &many.data()[300 * 4..],
            "the ground is exact"
        );
        let row: Vec<[u8; 4]> = back.data()[..300 * 4]
            .chunks_exact(4)
            .map(|p| [p[0], p[1], p[2], p[3]])
            .collect();
        assert!(
            row.iter().all(|p| p[1] == 200 && p[3] == 255),
            "nearest keeps green 200"
        );
    }
}
