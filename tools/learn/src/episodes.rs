//! What each training episode runs on.
//!
//! `--scenario` takes a comma-separated mix: built-in names, `random:SEED` (one fixed
//! generated world), scenario files, and `random` (the random-world generator: each
//! episode draws one of `--world-pool` worlds with seeds from [`crate::TRAIN_WORLD_BASE`]
//! up, never the `random:N` worlds an evaluation uses). An entry may carry a weight,
//! `paper-case2*2`. Each episode draws an entry by weight.
//!
//! The paper's Algorithm 2 "randomly sets the robot's pose in the scenario": with
//! probability `on_path` the episode starts at a random point of the scenario's shortest
//! feasible path (so the later parts of a route are practised before the policy can get
//! there), otherwise at the scenario's start; either way jittered in position and
//! heading, and redrawn if the footprint would overlap anything. The episode's seed
//! (people's phases, sensor noise, slip) has [`crate::TRAIN_SEED_BIT`] set.

use std::collections::HashMap;
use std::sync::Arc;

use sim::geometry::{Pose2, Vec2, wrap_angle};
use sim::scenario::Scenario;

use sim::rng::SeedableRng;

use crate::shaping::GeoField;
use crate::{SplitMix64, TRAIN_SEED_BIT, TRAIN_WORLD_BASE, below, mix, unit};

/// How starts are drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StartParams {
    /// Probability of starting on the shortest path instead of the scenario's start.
    pub on_path: f32,
    /// Position jitter, metres (uniform in +-).
    pub jitter_m: f32,
    /// Heading jitter, radians (uniform in +-).
    pub jitter_yaw: f32,
}

impl Default for StartParams {
    fn default() -> Self {
        Self {
            on_path: 0.5,
            jitter_m: 0.25,
            jitter_yaw: 0.6,
        }
    }
}

/// A scenario with its shortest path (for on-path starts).
#[derive(Debug)]
pub struct Prepared {
    pub scenario: Scenario,
    pub path: Vec<Vec2>,
    /// The geodesic distance-to-goal field (for `--shaping geodesic`).
    pub field: Arc<GeoField>,
}

impl Prepared {
    pub fn new(scenario: Scenario) -> Self {
        let path = sim::path::shortest_path(&scenario)
            .map(|p| p.points)
            .unwrap_or_default();
        let field = Arc::new(GeoField::new(&scenario));
        Self {
            scenario,
            path,
            field,
        }
    }
}

#[derive(Debug)]
enum Source {
    Fixed(Arc<Prepared>),
    Generator,
}

/// The training mix.
#[derive(Debug)]
pub struct Mix {
    sources: Vec<(Source, f32)>,
    names: Vec<String>,
    pool: usize,
    worlds: HashMap<u64, Arc<Prepared>>,
    pub start: StartParams,
}

/// One episode to run.
#[derive(Debug, Clone)]
pub struct EpisodeSpec {
    /// The mix entry (`paper-case1`, `random`, ...).
    pub label: String,
    /// The scenario, its start replaced by the drawn one.
    pub scenario: Scenario,
    pub seed: u64,
    /// What the scenario was prepared from (its shortest path and distance field).
    pub prepared: Arc<Prepared>,
}

impl Mix {
    /// Parses a `--scenario` list. `pool` is the number of generated worlds `random`
    /// draws from.
    pub fn parse(list: &[String], pool: usize, start: StartParams) -> Result<Self, String> {
        let mut sources = Vec::new();
        let mut names = Vec::new();
        for raw in list.iter().flat_map(|s| s.split(',')) {
            let raw = raw.trim();
            if raw.is_empty() {
                continue;
            }
            let (name, weight) = match raw.rsplit_once('*') {
                Some((n, w)) => {
                    let w: f32 = w
                        .parse()
                        .ok()
                        .filter(|w: &f32| w.is_finite() && *w > 0.0)
                        .ok_or_else(|| {
                            format!(
                                "--scenario {raw}: the weight after `*` must be a positive number"
                            )
                        })?;
                    (n, w)
                }
                None => (raw, 1.0),
            };
            if name == "random" {
                sources.push((Source::Generator, weight));
            } else {
                let s = Scenario::load(name).map_err(|e| e.to_string())?;
                sources.push((Source::Fixed(Arc::new(Prepared::new(s))), weight));
            }
            names.push(name.to_string());
        }
        if sources.is_empty() {
            return Err("--scenario: no scenario given".into());
        }
        Ok(Self {
            sources,
            names,
            pool: pool.max(1),
            worlds: HashMap::new(),
            start,
        })
    }

    /// The entries' names, in order.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// The fixed scenarios of the mix (for validation).
    pub fn fixed(&self) -> Vec<Arc<Prepared>> {
        self.sources
            .iter()
            .filter_map(|(s, _)| match s {
                Source::Fixed(p) => Some(p.clone()),
                Source::Generator => None,
            })
            .collect()
    }

    /// Whether the mix uses the generator.
    pub fn has_generator(&self) -> bool {
        self.sources
            .iter()
            .any(|(s, _)| matches!(s, Source::Generator))
    }

    /// Prepares every world of the pool now, on `threads` threads (1 or 2), instead of
    /// one at a time as episodes first draw them: a world's shortest path and distance
    /// field take milliseconds, and drawn episodes are the learner's serial part. The
    /// worlds are the same either way. Does nothing without the generator.
    pub fn prepare_pool(&mut self, threads: usize) {
        if !self.has_generator() {
            return;
        }
        let todo: Vec<u64> = (0..self.pool as u64)
            .map(|k| TRAIN_WORLD_BASE + k)
            .filter(|seed| !self.worlds.contains_key(seed))
            .collect();
        let prepare = |seeds: &[u64]| -> Vec<(u64, Arc<Prepared>)> {
            seeds
                .iter()
                .map(|&seed| {
                    let world = sim::random_world::generate(seed);
                    (seed, Arc::new(Prepared::new(world)))
                })
                .collect()
        };
        let split = if threads >= 2 { todo.len() / 2 } else { 0 };
        let (theirs, mine) = todo.split_at(split);
        let prepared = std::thread::scope(|s| {
            let other = s.spawn(|| prepare(theirs));
            let mut all = prepare(mine);
            // A panicked thread's worlds are prepared later, when drawn.
            all.extend(other.join().unwrap_or_default());
            all
        });
        self.worlds.extend(prepared);
    }

    /// Generated training world `k` of the pool (`k < pool`), cached.
    pub fn world(&mut self, k: u64) -> Arc<Prepared> {
        let seed = TRAIN_WORLD_BASE + k;
        self.worlds
            .entry(seed)
            .or_insert_with(|| Arc::new(Prepared::new(sim::random_world::generate(seed))))
            .clone()
    }

    /// The spec of training episode `episode` of a run seeded `train_seed`. Deterministic
    /// in `(train_seed, episode)` alone.
    pub fn episode(&mut self, train_seed: u64, episode: u64) -> EpisodeSpec {
        let mut rng = SplitMix64::seed_from_u64(mix(train_seed, episode));
        let total: f32 = self.sources.iter().map(|(_, w)| w).sum();
        let mut pick = unit(&mut rng) * total;
        let mut index = self.sources.len() - 1;
        for (i, (_, w)) in self.sources.iter().enumerate() {
            if pick < *w {
                index = i;
                break;
            }
            pick -= w;
        }
        let label = self.names[index].clone();
        let prepared = match &self.sources[index].0 {
            Source::Fixed(p) => p.clone(),
            Source::Generator => {
                let k = below(&mut rng, self.pool) as u64;
                self.world(k)
            }
        };
        let mut scenario = prepared.scenario.clone();
        scenario.start = draw_start(&prepared, &self.start, &mut rng);
        EpisodeSpec {
            label,
            scenario,
            seed: TRAIN_SEED_BIT | mix(train_seed ^ 0xE915, episode),
            prepared,
        }
    }
}

/// A start pose for `p` (see the module doc).
pub fn draw_start(p: &Prepared, params: &StartParams, rng: &mut SplitMix64) -> Pose2 {
    let s = &p.scenario;
    let sym = |rng: &mut SplitMix64, a: f32| (2.0 * unit(rng) - 1.0) * a;
    for _ in 0..20 {
        let (base, heading) = if p.path.len() >= 2 && unit(rng) < params.on_path {
            on_path(&p.path, 0.9 * unit(rng))
        } else {
            (s.start.position(), s.start.theta)
        };
        let pose = Pose2::new(
            base.x + sym(rng, params.jitter_m),
            base.y + sym(rng, params.jitter_m),
            wrap_angle(heading + sym(rng, params.jitter_yaw)),
        );
        let far_from_goal = pose.distance_to(s.goal) > s.goal_tolerance + 0.5;
        if far_from_goal && s.footprint_blocked(pose).is_none() {
            return pose;
        }
    }
    s.start
}

/// The point at fraction `u` of a polyline's length and the heading of its segment.
fn on_path(points: &[Vec2], u: f32) -> (Vec2, f32) {
    let total: f32 = points.windows(2).map(|w| (w[1] - w[0]).length()).sum();
    let mut left = u.clamp(0.0, 1.0) * total;
    for w in points.windows(2) {
        let d = w[1] - w[0];
        let len = d.length();
        if left <= len && len > 0.0 {
            return (w[0] + d * (left / len), d.y.atan2(d.x));
        }
        left -= len;
    }
    let n = points.len();
    let d = points[n - 1] - points[n - 2];
    (points[n - 1], d.y.atan2(d.x))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn episodes_are_deterministic_and_follow_the_mix() {
        let list = vec!["paper-case1,paper-case2*2".to_string(), "random".into()];
        let mut a = Mix::parse(&list, 10, StartParams::default()).unwrap();
        let mut b = Mix::parse(&list, 10, StartParams::default()).unwrap();
        let mut counts = HashMap::new();
        for e in 0..200 {
            let x = a.episode(5, e);
            let y = b.episode(5, e);
            assert_eq!(
                (x.seed, &x.label, x.scenario.start),
                (y.seed, &y.label, y.scenario.start)
            );
            assert!(x.seed & TRAIN_SEED_BIT != 0);
            assert!(x.scenario.footprint_blocked(x.scenario.start).is_none());
            if x.label == "random" {
                assert!(x.scenario.name.starts_with("random:"));
                let seed: u64 = x.scenario.name[7..].parse().unwrap();
                assert!((TRAIN_WORLD_BASE..TRAIN_WORLD_BASE + 10).contains(&seed));
            }
            *counts.entry(x.label).or_insert(0) += 1;
        }
        // weights 1 : 2 : 1
        assert!(counts["paper-case2"] > counts["paper-case1"]);
        assert!(counts["random"] > 20);
        assert_ne!(a.episode(5, 0).seed, a.episode(6, 0).seed);
    }

    /// Computed before the trainers' generator moved to `sim::rng`: the episodes of a
    /// seed must never change (`floe train --seed S` gives the same policy).
    #[test]
    fn first_episodes_are_pinned() {
        let list = ["paper-case1,paper-case2,random".to_string()];
        let mut mix = Mix::parse(&list, 500, StartParams::default()).unwrap();
        let pinned = [
            (
                0xd421_f54b_53ed_8ae5,
                [0x3f45_cafb, 0x3f91_c187, 0x3ee5_8c55],
            ),
            (
                0x9d87_f8be_855c_45d2,
                [0x3f8a_edc6, 0x3f4d_ed66, 0x3f3d_0207],
            ),
            (
                0xf78d_e5ad_9dd6_1d83,
                [0x3f7c_7ad9, 0x3f5c_dcae, 0x3f03_cfe2],
            ),
        ];
        for (e, (seed, start)) in pinned.into_iter().enumerate() {
            let spec = mix.episode(1, e as u64);
            let s = spec.scenario.start;
            assert_eq!(spec.label, "paper-case2");
            assert_eq!(spec.seed, seed, "episode {e}");
            assert_eq!([s.x, s.y, s.theta].map(f32::to_bits), start, "episode {e}");
        }
    }

    #[test]
    fn bad_lists_are_one_line_errors() {
        let e = Mix::parse(&["nope".into()], 1, StartParams::default()).unwrap_err();
        assert!(e.contains("nope") && !e.contains('\n'), "{e}");
        let e = Mix::parse(&["paper-case1*x".into()], 1, StartParams::default()).unwrap_err();
        assert!(e.contains("weight"), "{e}");
        assert!(Mix::parse(&[",".into()], 1, StartParams::default()).is_err());
    }

    #[test]
    fn points_along_a_polyline() {
        let pts = [
            Vec2::new(0.0, 0.0),
            Vec2::new(2.0, 0.0),
            Vec2::new(2.0, 2.0),
        ];
        let (p, h) = on_path(&pts, 0.25);
        assert!((p - Vec2::new(1.0, 0.0)).length() < 1e-5 && h.abs() < 1e-6);
        let (p, h) = on_path(&pts, 0.75);
        assert!((p - Vec2::new(2.0, 1.0)).length() < 1e-5);
        assert!((h - std::f32::consts::FRAC_PI_2).abs() < 1e-5);
    }
}
