//! `Env::step` and the 360-beam scan in `paper-case1`, against the bare ray casts they make.
//!
//! Run: `cargo bench -p sim --bench env_step`. The baselines cast the same rays from the
//! same poses straight at the static map's BVH, without people, noise or bookkeeping.

use divan::{Bencher, black_box};
use sim::env::Env;
use sim::geometry::Vec2;
use sim::lidar::{SCAN_BEAMS, beam_angle};
use sim::observation::POLICY_BEAMS;
use sim::scenario::Scenario;
use sim::world::World;

fn main() {
    divan::main();
}

/// Poses along a plausible route (start towards goal), to cast from.
fn poses(s: &Scenario) -> Vec<(Vec2, f32)> {
    let (a, b) = (s.start.position(), s.goal);
    (0..64)
        .map(|k| {
            let t = k as f32 / 64.0;
            (a + (b - a) * t * 0.9, s.start.theta + t * 2.0)
        })
        .collect()
}

#[divan::bench]
fn env_step(bencher: Bencher) {
    let mut env = Env::new(Scenario::load("paper-case1").unwrap());
    env.reset(1);
    let mut k = 0usize;
    bencher.bench_local(|| {
        k += 1;
        let step = env.step(black_box([2, 3, 2, 1, 2][k % 5]));
        if step.done {
            env.reset(k as u64);
        }
        step.obs
    });
}

#[divan::bench]
fn bare_rays_24(bencher: Bencher) {
    let s = Scenario::load("paper-case1").unwrap();
    let world = World::new(&s, 1);
    let poses = poses(&s);
    let mut k = 0usize;
    bencher.bench_local(|| {
        k = (k + 1) % poses.len();
        let (o, th) = poses[k];
        sum_of_rays(&world, o, th, POLICY_BEAMS.iter().copied())
    });
}

/// floe-sim's scan: the static map as one fan cast, people, noise.
#[divan::bench]
fn scan_360(bencher: Bencher) {
    let s = Scenario::load("paper-case1").unwrap();
    let mut world = World::new(&s, 1);
    let mut scan = [0.0f32; SCAN_BEAMS];
    bencher.bench_local(|| {
        world.scan(black_box(&mut scan));
        scan[0]
    });
    world.reset(2);
}

/// The static map alone, one BVH walk per ray.
#[divan::bench]
fn bare_rays_360(bencher: Bencher) {
    let s = Scenario::load("paper-case1").unwrap();
    let world = World::new(&s, 1);
    let (o, th) = (s.start.position(), s.start.theta);
    bencher.bench_local(|| sum_of_rays(&world, o, th, 0..SCAN_BEAMS));
}

/// The static map's ranges (12 m at most) of `beams` from `o`, heading `th`, summed.
fn sum_of_rays(world: &World, o: Vec2, th: f32, beams: impl Iterator<Item = usize>) -> f32 {
    beams
        .map(|i| {
            let a = th + beam_angle(i);
            world
                .map()
                .cast_ray(o, Vec2::new(a.cos(), a.sin()), 12.0)
                .unwrap_or(12.0)
        })
        .sum()
}
