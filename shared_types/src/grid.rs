//! [`OccupancyGrid`]: the SLAM-lite map, a 64 KiB sample that is always written in place in
//! shared memory (never built on the stack and copied).
//!
//! Cells hold log-odds clamped to `i8`: `0` unknown, `> 0` occupied, `< 0` free; the larger the
//! magnitude, the surer. Storage is row-major with a stride of `width` cells; row 0 is the row at
//! `origin_y`, and cell `(ix, iy)` covers
//! `[origin_x + ix * res, origin_x + (ix + 1) * res) x [origin_y + iy * res, origin_y + (iy + 1) * res)`.
//!
//! ```
//! use shared_types::{GRID_H, GRID_W, OccupancyGrid};
//!
//! // on the heap, built in place (a publisher uses `publish_with` and writes into the loan)
//! let mut grid = OccupancyGrid::new_boxed();
//! grid.set_geometry(0.05, -6.4, -6.4);
//! assert_eq!((grid.width as usize, grid.height as usize), (GRID_W, GRID_H));
//!
//! let (ix, iy) = grid.world_to_cell(1.0, 2.0).unwrap();
//! *grid.cell_mut(ix, iy).unwrap() = 100; // occupied
//! assert_eq!(grid.cell(ix, iy), Some(100));
//! assert_eq!(grid.cell(0, 0), Some(0)); // unknown
//! assert_eq!(grid.cell(GRID_W, 0), None);
//! ```

#[cfg(feature = "wire")]
use crate::wire;
use iceoryx2::prelude::{PlacementDefault, ZeroCopySend};

use crate::header::Header;

/// Cells per grid row (the maximum `width`).
pub const GRID_W: usize = 256;
/// Cells per grid column (the maximum `height`).
pub const GRID_H: usize = 256;
/// Capacity of [`OccupancyGrid::cells`].
pub const GRID_CELLS: usize = GRID_W * GRID_H;

/// Log-odds of a cell nothing is known about.
pub const LOG_ODDS_UNKNOWN: i8 = 0;

/// The occupancy map published by `floe-slam` on [`Topic::Grid`](crate::Topic::Grid).
#[repr(C)]
#[derive(Clone, Copy, PartialEq, ZeroCopySend, PlacementDefault)]
#[type_name("floe::OccupancyGrid::v1")]
#[cfg_attr(feature = "wire", derive(serde::Serialize, serde::Deserialize, schemars::JsonSchema))]
pub struct OccupancyGrid {
    /// Common header.
    #[cfg_attr(feature = "wire", serde(alias = "floe_header"))]
    pub header: Header,
    /// Cells per row in use, `<= GRID_W`; also the row stride of `cells`.
    pub width: u32,
    /// Rows in use, `<= GRID_H`.
    pub height: u32,
    /// Edge length of a cell, metres.
    #[cfg_attr(feature = "wire", serde(with = "wire::float"), schemars(with = "Option<f32>"))]
    pub resolution_m: f32,
    /// Always 0.
    #[cfg_attr(feature = "wire", serde(skip))]
    pub _pad: u32,
    /// World x of the lower-left corner of cell (0, 0), metres.
    #[cfg_attr(feature = "wire", serde(with = "wire::float"), schemars(with = "Option<f64>"))]
    pub origin_x: f64,
    /// World y of the lower-left corner of cell (0, 0), metres.
    #[cfg_attr(feature = "wire", serde(with = "wire::float"), schemars(with = "Option<f64>"))]
    pub origin_y: f64,
    /// Log-odds per cell (0 unknown, > 0 occupied, < 0 free), row-major, stride `width`.
    #[cfg_attr(
        feature = "wire",
        serde(
            alias = "data",
            serialize_with = "crate::wire::cells::serialize",
            deserialize_with = "crate::wire::cells::deserialize"
        ),
        schemars(schema_with = "crate::wire::cells::schema::<GRID_CELLS>")
    )]
    pub cells: [i8; GRID_CELLS],
}

const _: () =
    assert!(size_of::<OccupancyGrid>() == 56 + GRID_CELLS && align_of::<OccupancyGrid>() == 8);

impl Default for OccupancyGrid {
    /// All zero. This value is 64 KiB: prefer [`OccupancyGrid::new_boxed()`] or writing into a
    /// loan with [`Publisher::publish_with()`](crate::Publisher::publish_with).
    fn default() -> Self {
        Self {
            header: Header::default(),
            width: 0,
            height: 0,
            resolution_m: 0.0,
            _pad: 0,
            origin_x: 0.0,
            origin_y: 0.0,
            cells: [LOG_ODDS_UNKNOWN; GRID_CELLS],
        }
    }
}

impl core::fmt::Debug for OccupancyGrid {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let occupied = self.cells.iter().filter(|c| **c > 0).count();
        let free = self.cells.iter().filter(|c| **c < 0).count();
        f.debug_struct("OccupancyGrid")
            .field("header", &self.header)
            .field("width", &self.width)
            .field("height", &self.height)
            .field("resolution_m", &self.resolution_m)
            .field("origin_x", &self.origin_x)
            .field("origin_y", &self.origin_y)
            .field("occupied_cells", &occupied)
            .field("free_cells", &free)
            .finish_non_exhaustive()
    }
}

impl OccupancyGrid {
    /// An all-zero grid on the heap, initialised in place (no 64 KiB stack temporary).
    pub fn new_boxed() -> Box<Self> {
        let mut grid = Box::<Self>::new_uninit();
        // SAFETY: the box provides memory with the size and alignment of `Self` that is not
        // yet initialised, as iceoryx2's `PlacementDefault` contract requires; afterwards every
        // field (the derive covers all of them) is initialised.
        unsafe {
            Self::placement_default(grid.as_mut_ptr());
            grid.assume_init()
        }
    }

    /// Uses the full `GRID_W x GRID_H` extent with the given cell size and lower-left corner.
    pub fn set_geometry(&mut self, resolution_m: f32, origin_x: f64, origin_y: f64) {
        self.width = GRID_W as u32;
        self.height = GRID_H as u32;
        self.resolution_m = resolution_m;
        self.origin_x = origin_x;
        self.origin_y = origin_y;
    }

    /// The cells in use: the first `width * height` (at most [`GRID_CELLS`]).
    pub fn cells_in_use(&self) -> &[i8] {
        let n = (self.width as usize).saturating_mul(self.height as usize);
        &self.cells[..n.min(GRID_CELLS)]
    }

    /// Index of cell `(ix, iy)` into `cells`, `None` outside the grid or if the publisher sent
    /// an inconsistent `width`/`height`.
    pub fn index(&self, ix: usize, iy: usize) -> Option<usize> {
        let (w, h) = (self.width as usize, self.height as usize);
        (ix < w && iy < h && w * h <= GRID_CELLS).then(|| iy * w + ix)
    }

    /// Log-odds of cell `(ix, iy)`.
    pub fn cell(&self, ix: usize, iy: usize) -> Option<i8> {
        self.index(ix, iy).map(|i| self.cells[i])
    }

    /// Mutable log-odds of cell `(ix, iy)`.
    pub fn cell_mut(&mut self, ix: usize, iy: usize) -> Option<&mut i8> {
        self.index(ix, iy).map(|i| &mut self.cells[i])
    }

    /// The cell containing world point `(x, y)`, `None` outside the grid or for a
    /// non-positive or non-finite resolution.
    pub fn world_to_cell(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        let res = f64::from(self.resolution_m);
        if !(res.is_finite() && res > 0.0) {
            return None;
        }
        let fx = ((x - self.origin_x) / res).floor();
        let fy = ((y - self.origin_y) / res).floor();
        if !(fx >= 0.0 && fy >= 0.0 && fx < f64::from(self.width) && fy < f64::from(self.height)) {
            return None;
        }
        let (ix, iy) = (fx as usize, fy as usize);
        self.index(ix, iy).map(|_| (ix, iy))
    }

    /// World coordinates of the centre of cell `(ix, iy)` (not range-checked).
    pub fn cell_center(&self, ix: usize, iy: usize) -> (f64, f64) {
        let res = f64::from(self.resolution_m);
        (
            self.origin_x + (ix as f64 + 0.5) * res,
            self.origin_y + (iy as f64 + 0.5) * res,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn boxed_grid_is_zero_and_row_major() {
        let mut g = OccupancyGrid::new_boxed();
        assert!(g.cells.iter().all(|c| *c == 0));
        assert_eq!(g.cell(0, 0), None, "a zeroed grid has no extent yet");
        g.set_geometry(0.125, 0.0, 0.0);
        *g.cell_mut(3, 2).unwrap() = -5;
        assert_eq!(g.cells[2 * GRID_W + 3], -5);
        assert_eq!(g.world_to_cell(0.4375, 0.3125), Some((3, 2)));
        assert_eq!(g.world_to_cell(-0.01, 0.0), None);
        assert_eq!(g.world_to_cell(32.0, 0.0), None);
        assert_eq!(g.world_to_cell(31.99, 31.99), Some((255, 255)));
        assert_eq!(g.cell_center(3, 2), (0.4375, 0.3125));
    }

    #[test]
    fn inconsistent_extent_is_rejected() {
        let mut g = OccupancyGrid::new_boxed();
        g.width = 1024;
        g.height = 1024;
        assert_eq!(g.cell(0, 0), None);
        g.set_geometry(f32::NAN, 0.0, 0.0);
        assert_eq!(g.world_to_cell(1.0, 1.0), None);
    }
}
