//! `floe bench`: floe's performance figures, side by side with their baselines, in one run.
//!
//! - [`ipc`]: one hop between two processes through floe's ports, raw iceoryx2, a Unix
//!   socket and TCP over loopback, three payload sizes, busy-poll and event-driven.
//! - [`pipeline`]: the four real processes: lockstep ticks per second, realtime end-to-end
//!   latency, resident memory and heap allocations per tick.
//! - [`compute`]: `Env::step` against bare ray casts, one DQN forward pass, environment steps
//!   per second on one and two cores.
//!
//! [`run`] measures what the [`cli::Args`] ask for and returns a [`report::Report`], which
//! renders as a table ([`report::render`]) and serialises as JSON.

pub mod bridge;
pub mod cli;
pub mod compute;
pub mod ipc;
pub mod machine;
pub mod pipeline;
pub mod plots;
pub mod procs;
pub mod report;
pub mod stats;
pub mod view;

use std::collections::BTreeMap;
use std::time::Instant;

use floe_runtime::Shutdown;

use crate::cli::{Args, Budget, Section};
use crate::ipc::{IpcRow, Mode, Rounds};
use crate::machine::{CpuSnapshot, Machine};
use crate::pipeline::Bins;
use crate::report::{E2eModes, PipelineFigures, Report, SCHEMA};
use crate::stats::fmt_us;

fn section_name(s: Section) -> &'static str {
    match s {
        Section::Ipc => "ipc",
        Section::Pipeline => "pipeline",
        Section::Sim => "sim",
        Section::Policy => "policy",
        Section::Train => "train",
        Section::All => "all",
        Section::View => "view",
        Section::Bridge => "bridge",
    }
}

fn check(stop: &Shutdown) -> Result<(), String> {
    if stop.requested() {
        Err("interrupted".into())
    } else {
        Ok(())
    }
}

/// Runs the benchmark. Progress goes to stderr. Every process it starts is stopped and every
/// iceoryx2 resource it created is removed before it returns, also on error.
pub fn run(args: &Args, stop: &Shutdown) -> Result<Report, String> {
    let result = run_inner(args, stop);
    // Processes killed on the way (a SIGKILLed echo peer) leave their iceoryx2 resources:
    // sweep them.
    let _ = shared_types::cleanup_dead_nodes(None);
    result
}

fn run_inner(args: &Args, stop: &Shutdown) -> Result<Report, String> {
    let started = Instant::now();
    let machine = Machine::detect();
    let budget = Budget::new(args.quick, args.rounds);
    let exe = std::env::current_exe()
        .map_err(|e| format!("cannot locate the floe-bench executable: {e}"))?;
    let section = args.section;
    // Find the binaries before measuring anything, so a missing one fails at once.
    let dir = procs::bin_dir(args.bin_dir.as_deref())?;
    let bins = if section.includes(Section::Pipeline)
        || section.includes(Section::View)
        || section.includes(Section::Bridge)
    {
        Some(Bins::find(&dir)?)
    } else {
        None
    };
    // The DQN trainer is optional: without it the train figures fall back to Env::step.
    let trainer = procs::find_bin(&dir, "floe-train").ok();
    let tmp = procs::scratch_dir()?;
    if machine.profile != "release" {
        eprintln!(
            "floe bench: warning: this is a {} build; build release for figures worth quoting",
            machine.profile
        );
    }

    let mut report = Report {
        schema: SCHEMA,
        machine,
        quick: args.quick,
        section: section_name(section).into(),
        duration_s: 0.0,
        ipc: None,
        pipeline: None,
        sim: None,
        policy: None,
        train: None,
        view: None,
        bridge: None,
        memory: None,
        ipc_costs: None,
        others_cpu_pct: BTreeMap::new(),
        targets: Vec::new(),
    };
    let load = |name: &str, since: Option<CpuSnapshot>, report: &mut Report| {
        if let (Some(a), Some(b)) = (since, CpuSnapshot::now())
            && let Some(pct) = a.others_pct(&b)
        {
            report.others_cpu_pct.insert(name.to_string(), pct);
        }
    };

    if section.includes(Section::Ipc) {
        let since = CpuSnapshot::now();
        let cases = ipc::all_cases();
        let mut hists: Vec<_> = cases.iter().map(|_| stats::histogram()).collect();
        let rounds = Rounds {
            warmup: budget.warmup,
            measured: (budget.rounds / budget.passes).max(1),
        };
        for pass in 0..budget.passes {
            for (i, case) in cases.iter().enumerate() {
                check(stop)?;
                let h = ipc::run_case(*case, rounds, &exe, &tmp, stop).map_err(|e| {
                    format!(
                        "ipc {} {} {} B: {e}",
                        case.transport.name(),
                        case.mode.name(),
                        case.payload.bytes()
                    )
                })?;
                hists[i]
                    .add(&h)
                    .map_err(|e| format!("cannot merge histograms: {e:?}"))?;
                let q = stats::quantiles(&h);
                eprintln!(
                    "floe bench: ipc pass {}/{} {:>2}/{}  {:<8} {:<5} {:>6} B  {:<7}  p50 {:>6} us  p99 {:>6} us",
                    pass + 1,
                    budget.passes,
                    i + 1,
                    cases.len(),
                    case.transport.name(),
                    case.mode.name(),
                    case.payload.bytes(),
                    if case.read { "reads" } else { "no read" },
                    fmt_us(q.p50_us),
                    fmt_us(q.p99_us)
                );
            }
        }
        report.ipc = Some(
            cases
                .iter()
                .zip(&hists)
                .map(|(c, h)| IpcRow::new(*c, h))
                .collect(),
        );
        report.ipc_costs = Some(ipc::hop_costs()?);
        load("ipc", since, &mut report);
    }

    if let Some(bins) = bins
        .as_ref()
        .filter(|_| section.includes(Section::Pipeline))
    {
        let since = CpuSnapshot::now();
        let hop = |mode: Mode| -> Result<f64, String> {
            let same = |r: &&IpcRow| r.is(ipc::Transport::Floe, mode, ipc::Payload::Scan, false);
            if let Some(r) = report.ipc.as_ref().and_then(|rows| rows.iter().find(same)) {
                return Ok(r.p50_us);
            }
            check(stop)?;
            let hop_budget = Budget::new(true, None);
            let r = ipc::floe_scan_hop(mode, &hop_budget, &exe, &tmp, stop)
                .map_err(|e| format!("pipeline baseline hop ({}): {e}", mode.name()))?;
            eprintln!(
                "floe bench: pipeline baseline: one floe hop, 1480 B, {}: p50 {} us",
                mode.name(),
                fmt_us(r.p50_us)
            );
            Ok(r.p50_us)
        };
        let hop_event = hop(Mode::Event)?;
        let hop_poll = hop(Mode::Poll)?;
        // Several runs per mode, the modes interleaved so that a burst of load from other
        // users of the machine does not fall on one mode only; the median is reported.
        let pinning = floe_launch::rt::Pinning::for_cpus(&floe_launch::rt::usable_cpus());
        let mut modes = vec![(false, None), (true, None)];
        if let Some(p) = &pinning {
            modes.extend([(false, Some(p)), (true, Some(p))]);
        }
        let mut runs: Vec<Vec<pipeline::Lockstep>> = vec![Vec::new(); modes.len()];
        for k in 0..budget.lockstep_runs {
            for (m, &(busy, pinned)) in modes.iter().enumerate() {
                check(stop)?;
                let name = format!(
                    "{}{}",
                    if busy { "poll" } else { "event" },
                    if pinned.is_some() { ", pinned" } else { "" }
                );
                let l = pipeline::lockstep(bins, budget.lockstep_episodes, busy, pinned, stop)
                    .map_err(|e| format!("pipeline lockstep ({name}): {e}"))?;
                eprintln!(
                    "floe bench: pipeline lockstep {name} run {}/{}: {:.0} ticks/s ({} ticks in {:.2} s)",
                    k + 1,
                    budget.lockstep_runs,
                    l.ticks_per_s,
                    l.timed_ticks,
                    l.timed_s
                );
                runs[m].push(l);
            }
        }
        // in the order of `modes`; the pinned two are `None` when they did not run
        let mut medians = runs.into_iter().map(pipeline::median_run);
        let mut next = || medians.next().flatten();
        let (event_lock, poll_lock, event_pinned, poll_pinned) = (next(), next(), next(), next());
        let mut e2e = Vec::new();
        for busy in [false, true] {
            check(stop)?;
            let name = if busy { "poll" } else { "event" };
            let e = pipeline::realtime(
                bins,
                budget.realtime_sim_s,
                budget.realtime_speed,
                busy,
                stop,
            )
            .map_err(|e| format!("pipeline realtime ({name}): {e}"))?;
            eprintln!(
                "floe bench: pipeline realtime {name}: e2e p50 {} us, p99 {} us, max {} us ({} samples)",
                fmt_us(e.p50),
                fmt_us(e.p99),
                fmt_us(e.max),
                e.samples
            );
            e2e.push(e);
        }
        check(stop)?;
        let one = pipeline::in_process(budget.lockstep_episodes)
            .map_err(|e| format!("pipeline in-process: {e}"))?;
        let in_process = one.ticks_per_s;
        eprintln!("floe bench: pipeline in one process (no IPC): {in_process:.0} ticks/s");
        report.memory = event_lock.as_ref().map(|l| l.memory.clone());
        report.pipeline = Some(PipelineFigures {
            lockstep_ticks_per_s: event_lock.as_ref().map(|l| l.ticks_per_s),
            lockstep_ticks_per_s_poll: poll_lock.as_ref().map(|l| l.ticks_per_s),
            lockstep_ticks_per_s_in_process: Some(in_process),
            in_process_far_cells_us_per_tick: Some(one.far_cells_us_per_tick),
            lockstep_ticks_per_s_pinned: event_pinned.as_ref().map(|l| l.ticks_per_s),
            lockstep_ticks_per_s_poll_pinned: poll_pinned.as_ref().map(|l| l.ticks_per_s),
            e2e_us: E2eModes {
                event: e2e.first().copied(),
                poll: e2e.get(1).copied(),
            },
            hop_p50_us: Some(hop_event),
            hop_p50_us_poll: Some(hop_poll),
            chain_hops: pipeline::CHAIN_HOPS,
            lockstep_event: event_lock,
            lockstep_poll: poll_lock,
            lockstep_event_pinned: event_pinned,
            lockstep_poll_pinned: poll_pinned,
            pinning,
            scenario: pipeline::SCENARIO,
            policy: pipeline::POLICY,
            realtime_speed: budget.realtime_speed,
        });
        load("pipeline", since, &mut report);
    }

    if section.includes(Section::Sim) {
        check(stop)?;
        let since = CpuSnapshot::now();
        let s = compute::sim_figures(&budget)?;
        eprintln!(
            "floe bench: sim: {:.0} Env::step/s, {:.0} bare 24-ray scans/s",
            s.steps_per_s, s.scans_per_s_bare
        );
        report.sim = Some(s);
        load("sim", since, &mut report);
    }
    if section.includes(Section::Policy) {
        check(stop)?;
        let since = CpuSnapshot::now();
        let p = compute::policy_figures(&budget);
        eprintln!("floe bench: policy: forward {:.0} ns", p.forward_ns);
        report.policy = Some(p);
        load("policy", since, &mut report);
    }
    if section.includes(Section::Train) {
        check(stop)?;
        let since = CpuSnapshot::now();
        let t = compute::train_figures(&budget, trainer.as_deref(), &tmp, stop)
            .map_err(|e| format!("train: {e}"))?;
        eprintln!(
            "floe bench: train: {:.0} env steps/s on 1 core, {:.0} on 2 ({})",
            t.env_steps_per_s_1core, t.env_steps_per_s_2core, t.source
        );
        report.train = Some(t);
        load("train", since, &mut report);
    }
    if let (Some(bins), true) = (&bins, section.includes(Section::View)) {
        check(stop)?;
        let since = CpuSnapshot::now();
        let view_bin = procs::find_bin(&dir, "floe-view")?;
        let (pairs, episode_s) = if args.quick { (1, 10.0) } else { (3, 15.0) };
        let v = view::measure(bins, &view_bin, pairs, episode_s, tmp.path(), stop)
            .map_err(|e| format!("view: {e}"))?;
        eprintln!(
            "floe bench: view: CPU {:.1} % of a core; e2e p50 {} us with, {} us without",
            v.view_cpu_pct_median,
            fmt_us(v.stack.e2e_p50_with_us),
            fmt_us(v.stack.e2e_p50_without_us)
        );
        report.view = Some(v);
        load("view", since, &mut report);
    }
    if let (Some(bins), true) = (&bins, section.includes(Section::Bridge)) {
        check(stop)?;
        let since = CpuSnapshot::now();
        let zenoh_bin = procs::find_bin(&dir, "floe-zenoh")?;
        let b = bridge::measure(bins, &zenoh_bin, args.quick, tmp.path(), stop)
            .map_err(|e| format!("bridge: {e}"))?;
        report.bridge = Some(b);
        load("bridge", since, &mut report);
    }
    report.duration_s = started.elapsed().as_secs_f64();
    report.targets = report::targets(&report);
    Ok(report)
}
