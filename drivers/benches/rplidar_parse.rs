//! RPLIDAR decoder throughput on an emulated (recorded-style) stream, to compare with the
//! A2's wire rate: 115,200 baud = 11,520 bytes/s (standard mode needs 10,000 bytes/s at
//! 2,000 samples/s; express 10,500 at 4,000).

use divan::counter::BytesCount;
use floe_devices::rplidar::decode::{Decoder, Event};
use floe_devices::rplidar::device::{EmulatedConfig, EmulatedLidar};
use floe_devices::rplidar::protocol::Request;

fn main() {
    divan::main();
}

/// One second of scan (10 revolutions of a room with some no-returns), with a few bytes
/// of line noise every 997 bytes, as a recording would have.
fn stream(request: Request) -> Vec<u8> {
    let mut dev = EmulatedLidar::new(EmulatedConfig::default());
    let mut out = Vec::new();
    let mut req = Request::SetMotorPwm(660).encode().as_bytes().to_vec();
    req.extend_from_slice(request.encode().as_bytes());
    dev.receive(&req, 0, &mut out).expect("vec write");
    let mut world = |b: &mut [f32; 360]| {
        for (i, r) in b.iter_mut().enumerate() {
            *r = if i % 17 == 0 {
                f32::INFINITY
            } else {
                1.0 + (i % 90) as f32 * 0.05
            };
        }
    };
    for t in 1..=100u64 {
        dev.poll(t * 10_000_000, &mut world, &mut out)
            .expect("vec write");
    }
    let mut noisy = Vec::with_capacity(out.len() + out.len() / 997 * 3);
    for (i, chunk) in out.chunks(997).enumerate() {
        noisy.extend_from_slice(chunk);
        if i > 0 {
            noisy.extend_from_slice(&[0x00, 0xFF, 0x3C]);
        }
    }
    noisy
}

fn decode(bytes: &[u8]) -> u64 {
    let mut d = Decoder::new();
    let mut n = 0u64;
    // Reads of 64 bytes, as from a serial port.
    for c in bytes.chunks(64) {
        d.feed(c, |e| {
            if let Event::Samples(s) = e {
                n += s.len() as u64;
            }
        });
    }
    n
}

#[divan::bench]
fn standard(bencher: divan::Bencher) {
    let bytes = stream(Request::Scan);
    bencher
        .counter(BytesCount::of_slice(&bytes))
        .bench(|| decode(divan::black_box(&bytes)));
}

#[divan::bench]
fn express(bencher: divan::Bencher) {
    let bytes = stream(Request::ExpressScan);
    bencher
        .counter(BytesCount::of_slice(&bytes))
        .bench(|| decode(divan::black_box(&bytes)));
}
