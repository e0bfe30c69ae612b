//! `floe-sim`: the simulated world as a process.
//!
//! Publishes `scan`, `wheel_ticks`, `ground_truth`, `episode` and `goal`; applies
//! `wheel_cmd`. Prints one JSON line per episode on stdout when it ends. Exit status: 0 if
//! every episode reached the goal, 3 if one ended in a collision or timeout, 130 if
//! interrupted, 1 on an error. The logic is [`floe_sim::SimNode`] (world, clock, the order
//! of a tick's samples); this loop moves the samples.

use std::io::Write;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Parser;
use floe_runtime::{ClockMode, Shutdown};
use floe_sim::{ClockStep, SimArgs, SimClock, SimCore, SimNode, SimPublishers};
use shared_types::alloc_count::{CountingAlloc, LoopStats};
use shared_types::{FloeNode, Waiter, WheelCommand, monotonic_ns};
use sim::episode::Outcome;
use sim::scenario::Scenario;

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

/// How a run ended.
enum RunEnd {
    /// Every episode ran to its end; whether each reached the goal.
    Done {
        all_goal: bool,
    },
    Interrupted,
}

fn run(args: &SimArgs, shutdown: &Shutdown, stats: &mut LoopStats) -> anyhow::Result<RunEnd> {
    let per_episode = args.common.scenario == floe_sim::RANDOM_PER_EPISODE;
    let core = if per_episode {
        SimCore::random_worlds(args.seed)
    } else {
        let mut scenario = Scenario::load(&args.common.scenario).map_err(anyhow::Error::msg)?;
        if let Some(t) = args.max_sim_seconds {
            scenario.max_sim_seconds = t;
        }
        SimCore::new(scenario, args.seed)
    };
    let node = FloeNode::builder("floe-sim")
        .namespace(args.common.namespace()?)
        .create()?;
    let cmds = node.subscriber::<WheelCommand>()?;
    let waiter = Waiter::new(node.listener::<WheelCommand>()?, args.common.wait_mode());
    let mut ports = SimPublishers::open(&node)?;
    let ready_timeout = Duration::from_secs_f64(args.ready_timeout.min(1e9));
    if !args.no_wait_ready
        && !floe_sim::ready::wait_for_peers(&node, ready_timeout, || shutdown.requested())?
    {
        return Ok(RunEnd::Interrupted);
    }
    let mut trajectory = match &args.trajectory {
        Some(path) => Some(floe_sim::trajectory::Writer::create(path)?),
        None => None,
    };
    let clock = match args.clock {
        ClockMode::Lockstep => {
            SimClock::lockstep(Duration::from_secs_f64(args.stall_timeout.min(1e9)))
        }
        ClockMode::Realtime => SimClock::realtime(core.world().scenario().dt as f64, args.speed),
    };
    let mut sim = SimNode::new(core, clock);
    let mut all_goal = true;
    let mut total_ticks = 0u64;
    for k in 0..args.episodes {
        sim.start_episode(k, Instant::now());
        let mut interrupted = false;
        loop {
            stats.on_tick(ports.sent(), cmds.missed());
            let stamp = monotonic_ns();
            sim.publish_tick(stamp, Instant::now(), &mut ports)?;
            if let Some(w) = trajectory.as_mut() {
                w.write_pose(sim.core())?;
            }
            let wheels = loop {
                while let Some(c) = cmds.receive()? {
                    sim.on_wheel_command(&c, monotonic_ns());
                }
                if shutdown.requested() {
                    break None;
                }
                match sim.poll(Instant::now()) {
                    ClockStep::Apply(wheels) => break Some(wheels),
                    ClockStep::Wait(d) => waiter.wait(d)?,
                    ClockStep::Stalled { tick, seconds } => anyhow::bail!(
                        "lockstep stalled: no wheel command for tick {tick} within {seconds} s (is floe-drive running, and floe-policy?)"
                    ),
                }
            };
            let Some(wheels) = wheels else {
                interrupted = true;
                break;
            };
            total_ticks += 1;
            if sim.apply(wheels).is_done() || args.max_total_ticks.is_some_and(|m| total_ticks >= m)
            {
                break;
            }
        }
        stats.stop(ports.sent());
        stats.set_missed(cmds.missed());
        if let Some(w) = trajectory.as_mut() {
            if !interrupted {
                w.write_pose(sim.core())?;
            }
            w.flush()?;
        }
        // Final status, so every subscriber sees how the episode ended.
        sim.publish_final(monotonic_ns(), &mut ports)?;
        let mut out = std::io::stdout().lock();
        serde_json::to_writer(&mut out, &sim.summary())?;
        writeln!(out)
            .and_then(|()| out.flush())
            .context("writing the summary")?;
        all_goal &= sim.core().tracker().outcome == Outcome::Goal;
        if interrupted {
            return Ok(RunEnd::Interrupted);
        }
        if args.max_total_ticks.is_some_and(|m| total_ticks >= m) {
            break;
        }
    }
    Ok(RunEnd::Done { all_goal })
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
