//! `floe-sim`: the simulated world as a process.
//!
//! Publishes `scan`, `wheel_ticks`, `ground_truth`, `episode`, `goal` and `people`; applies
//! `wheel_cmd`. Prints one JSON line per episode on stdout when it ends. Exit status: 0 if
//! every episode reached the goal, 3 if one ended in a collision or timeout, 130 if
//! interrupted, 1 on an error. The logic is [`floe_sim::SimNode`] (world, clock, the order
//! of a tick's samples); this loop moves the samples.

use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use clap::Parser;
use floe_runtime::Shutdown;
use floe_sim::emulate::{Emulator, EmulatorPorts};
use floe_sim::{SimArgs, SimInputs, SimNode, SimPublishers};
use shared_types::alloc_count::{CountingAlloc, LoopStats};
use shared_types::{FloeNode, monotonic_ns};
use sim::episode::Outcome;

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

/// How a run ended: every episode ran to its end (whether each reached the goal), or not.
enum RunEnd {
    Done { all_goal: bool },
    Interrupted,
}

fn run(args: &SimArgs, shutdown: &Shutdown, stats: &mut LoopStats) -> anyhow::Result<RunEnd> {
    if let Some(dir) = &args.emulate {
        return run_emulated(args, dir, shutdown, stats);
    }
    let core = args.core()?;
    let node = FloeNode::builder("floe-sim")
        .namespace(args.common.namespace()?)
        .create()?;
    // One floe-sim per namespace: a second stack here is refused, not cross-wired.
    let _claim = node.claim("floe-sim")?;
    let inputs = SimInputs::open(&node, args.common.wait_mode())?;
    let mut ports = SimPublishers::open(&node)?;
    let stop = || shutdown.requested();
    if !args.no_wait_ready && !floe_sim::ready::wait_for_peers(&node, args.ready_timeout(), stop)? {
        return Ok(RunEnd::Interrupted);
    }
    let mut trajectory = match &args.trajectory {
        Some(path) => Some(floe_sim::trajectory::Writer::create(path)?),
        None => None,
    };
    let clock = args.clock(core.world().scenario().dt as f64);
    let mut sim = SimNode::new(core, clock);
    let (mut all_goal, mut total_ticks) = (true, 0u64);
    for k in 0..args.episodes {
        sim.start_episode(k, Instant::now());
        let interrupted = loop {
            stats.on_tick(ports.sent(), inputs.missed());
            sim.publish_tick(monotonic_ns(), Instant::now(), &mut ports)?;
            if let Some(w) = trajectory.as_mut() {
                w.write_pose(sim.core())?;
            }
            let Some(wheels) = inputs.next_wheels(&mut sim, stop)? else {
                break true;
            };
            total_ticks += 1;
            if sim.apply(wheels).is_done() || args.out_of_ticks(total_ticks) {
                break false;
            }
        };
        stats.finish(ports.sent(), inputs.missed());
        if let Some(w) = trajectory.as_mut() {
            if !interrupted {
                w.write_pose(sim.core())?;
            }
            w.flush()?;
        }
        // Final status, so every subscriber sees how the episode ended.
        sim.publish_final(monotonic_ns(), &mut ports)?;
        let summary = sim.summary();
        summary
            .write_line(std::io::stdout().lock())
            .context("writing the summary")?;
        all_goal &= summary.outcome == Outcome::Goal;
        if interrupted {
            return Ok(RunEnd::Interrupted);
        }
        if args.out_of_ticks(total_ticks) {
            break;
        }
    }
    Ok(RunEnd::Done { all_goal })
}

/// `--emulate DIR`: the emulated robot, in real time, until its episode ends.
fn run_emulated(
    args: &SimArgs,
    dir: &std::path::Path,
    shutdown: &Shutdown,
    stats: &mut LoopStats,
) -> anyhow::Result<RunEnd> {
    let mut core = args.core()?;
    core.set_period(1.0 / floe_sim::emulate::FRAME_HZ as f32);
    core.start_episode(0);
    let node = FloeNode::builder("floe-sim")
        .namespace(args.common.namespace()?)
        .create()?;
    let _claim = node.claim("floe-sim")?;
    let mut emulator = Emulator::new(core, dir, args.fault.clone())?;
    let (lidar, motors) = emulator.links();
    eprintln!(
        "floe-sim: emulated robot: RPLIDAR on {}, motor controller on {}",
        lidar.display(),
        motors.display()
    );
    let ports = EmulatorPorts::open(&node, !args.no_goal)?;
    ports.publish_goal(emulator.core())?;
    let mut trajectory = match &args.trajectory {
        Some(path) => Some(floe_sim::trajectory::Writer::create(path)?),
        None => None,
    };
    let result = (|| -> anyhow::Result<RunEnd> {
        let outcome = loop {
            if shutdown.requested() {
                break None;
            }
            let Some(outcome) = emulator.serve()? else {
                continue;
            };
            stats.on_tick(ports.sent(), 0);
            if let Some(w) = trajectory.as_mut() {
                w.write_pose(emulator.core())?;
            }
            ports.publish_frame(emulator.core())?;
            if outcome.is_done() || args.out_of_ticks(emulator.core().world().tick()) {
                break Some(outcome);
            }
        };
        stats.finish(ports.sent(), 0);
        if let Some(w) = trajectory.as_mut() {
            w.flush()?;
        }
        let summary = emulator.core().summary(&floe_sim::Latency::new());
        summary
            .write_line(std::io::stdout().lock())
            .context("writing the summary")?;
        Ok(match outcome {
            None => RunEnd::Interrupted,
            Some(o) => RunEnd::Done {
                all_goal: o == Outcome::Goal,
            },
        })
    })();
    // The device links go when `emulator` drops.
    result
}

fn main() -> ExitCode {
    let args = SimArgs::parse();
    let mut end = None;
    let code = args.common.main("floe-sim", |shutdown, stats| {
        end = Some(run(&args, shutdown, stats)?);
        Ok(())
    });
    match end {
        Some(RunEnd::Done { all_goal: true }) => ExitCode::SUCCESS,
        Some(RunEnd::Done { all_goal: false }) => ExitCode::from(3),
        Some(RunEnd::Interrupted) => ExitCode::from(130),
        None => code,
    }
}
