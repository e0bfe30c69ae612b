//! The report: the JSON document (stable keys, so runs can be compared across commits), the
//! performance targets with their verdicts, and the human-readable table.

use std::fmt::Write as _;

use std::collections::BTreeMap;

use serde::Serialize;

use crate::compute::{NO_TRAINER, PolicyFigures, SimFigures, TrainFigures};
use crate::ipc::{HopCosts, IpcRow, Mode, Payload, Transport};
use crate::machine::Machine;
use crate::pipeline::{CHAIN_HOPS, E2e, Lockstep, MemoryRow};
use crate::stats::{fmt_rate, fmt_ratio, fmt_us, ratio};

/// The JSON layout's name; bump it when a key changes meaning.
pub const SCHEMA: &str = "floe-bench-v1";

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct E2eModes {
    pub event: Option<E2e>,
    pub poll: Option<E2e>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PipelineFigures {
    /// Lockstep, event-driven (the processes' default).
    pub lockstep_ticks_per_s: Option<f64>,
    pub lockstep_ticks_per_s_poll: Option<f64>,
    /// The same episodes' step functions in one process, no IPC, one thread.
    pub lockstep_ticks_per_s_in_process: Option<f64>,
    /// Of the in-process tick, SLAM-lite's far cells (the processes trace them off the
    /// tick's critical path), microseconds.
    pub in_process_far_cells_us_per_tick: Option<f64>,
    /// Lockstep with the processes pinned to CPUs ([`PipelineFigures::pinning`]).
    pub lockstep_ticks_per_s_pinned: Option<f64>,
    pub lockstep_ticks_per_s_poll_pinned: Option<f64>,
    /// Realtime: scan published -> the wheel command it caused received by the sim.
    pub e2e_us: E2eModes,
    /// One floe hop (1480 B scan, receiver not reading) of the same run, event-driven.
    pub hop_p50_us: Option<f64>,
    pub hop_p50_us_poll: Option<f64>,
    /// IPC hops in the end-to-end chain.
    pub chain_hops: u32,
    pub lockstep_event: Option<Lockstep>,
    pub lockstep_poll: Option<Lockstep>,
    pub lockstep_event_pinned: Option<Lockstep>,
    pub lockstep_poll_pinned: Option<Lockstep>,
    /// Where the pinned runs ran (`None`: under two usable CPUs, not run).
    pub pinning: Option<floe_launch::rt::Pinning>,
    pub scenario: &'static str,
    pub policy: &'static str,
    pub realtime_speed: f64,
}

/// One of the issue's figures to reach.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Target {
    pub name: String,
    pub value: Option<f64>,
    pub unit: &'static str,
    /// E.g. `<= 1.2`.
    pub goal: String,
    /// `None` when the figure was not measured in this run.
    pub met: Option<bool>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    pub schema: &'static str,
    pub machine: Machine,
    pub quick: bool,
    pub section: String,
    pub duration_s: f64,
    pub ipc: Option<Vec<IpcRow>>,
    pub pipeline: Option<PipelineFigures>,
    pub sim: Option<SimFigures>,
    pub policy: Option<PolicyFigures>,
    pub train: Option<TrainFigures>,
    /// The live view's cost (`floe bench view`).
    pub view: Option<crate::view::ViewFigures>,
    /// The Zenoh bridge's cost (`floe bench bridge`).
    pub bridge: Option<crate::bridge::BridgeFigures>,
    pub memory: Option<Vec<MemoryRow>>,
    /// What floe's ports pay beyond raw iceoryx2 per hop in poll mode (in one process).
    pub ipc_costs: Option<HopCosts>,
    /// Percent of the machine's CPU time other processes used while each section ran
    /// (the machine is shared: figures measured under load are worse).
    pub others_cpu_pct: BTreeMap<String, f64>,
    pub targets: Vec<Target>,
}

pub const FLOE_OVER_IOX_MAX: f64 = 1.2;
pub const UDS_OVER_IOX_MIN: f64 = 10.0;
pub const LOCKSTEP_MIN: f64 = 5000.0;
/// Lockstep busy-polling, and the same step functions in one process, ticks per second.
pub const LOCKSTEP_FAST_MIN: f64 = 8000.0;

fn row(rows: &[IpcRow], t: Transport, m: Mode, p: Payload, read: bool) -> Option<&IpcRow> {
    rows.iter().find(|r| r.is(t, m, p, read))
}

/// `transport`'s p50 over iceoryx2's, same payload, mode and reading.
pub fn p50_over_iceoryx2(
    rows: &[IpcRow],
    t: Transport,
    m: Mode,
    p: Payload,
    read: bool,
) -> Option<f64> {
    let a = row(rows, t, m, p, read)?;
    let b = row(rows, Transport::Iceoryx2, m, p, read)?;
    ratio(a.p50_us, b.p50_us)
}

/// The issue's targets, judged on what this report measured.
pub fn targets(r: &Report) -> Vec<Target> {
    let mut v = Vec::new();
    if let Some(ipc) = r.ipc.as_deref() {
        ipc_targets(ipc, &mut v);
    }
    if let Some(p) = &r.pipeline {
        let value = p.lockstep_ticks_per_s;
        v.push(Target {
            name: "lockstep pipeline, event-driven".into(),
            value,
            unit: "ticks/s",
            goal: format!(">= {LOCKSTEP_MIN}"),
            met: value.map(|x| x >= LOCKSTEP_MIN),
        });
        for (name, value) in [
            ("lockstep pipeline, busy-poll", p.lockstep_ticks_per_s_poll),
            (
                "lockstep pipeline, busy-poll, pinned",
                p.lockstep_ticks_per_s_poll_pinned,
            ),
            (
                "same step functions in one process",
                p.lockstep_ticks_per_s_in_process,
            ),
        ] {
            if value.is_some() {
                v.push(Target {
                    name: name.into(),
                    value,
                    unit: "ticks/s",
                    goal: format!(">= {LOCKSTEP_FAST_MIN}"),
                    met: value.map(|x| x >= LOCKSTEP_FAST_MIN),
                });
            }
        }
    }
    for m in r.memory.as_deref().unwrap_or(&[]) {
        v.push(Target {
            name: format!("{}: floe's own allocations per tick", m.process),
            value: Some(m.floe_allocs_per_tick),
            unit: "/tick",
            goal: "= 0".into(),
            met: Some(m.floe_allocations == 0),
        });
    }
    v
}

fn ipc_targets(ipc: &[IpcRow], v: &mut Vec<Target>) {
    for p in Payload::ALL {
        for m in Mode::ALL {
            let value = p50_over_iceoryx2(ipc, Transport::Floe, m, p, false);
            v.push(Target {
                name: format!(
                    "floe hop / raw iceoryx2 hop, p50, {} B, {}",
                    p.bytes(),
                    m.name()
                ),
                value,
                unit: "x",
                goal: format!("<= {FLOE_OVER_IOX_MAX}"),
                met: value.map(|x| x <= FLOE_OVER_IOX_MAX),
            });
        }
    }
    let value = p50_over_iceoryx2(ipc, Transport::Uds, Mode::Poll, Payload::Grid, false);
    v.push(Target {
        name: format!(
            "Unix socket / iceoryx2, p50, {} B, poll",
            Payload::Grid.bytes()
        ),
        value,
        unit: "x",
        goal: format!(">= {UDS_OVER_IOX_MIN}"),
        met: value.map(|x| x >= UDS_OVER_IOX_MIN),
    });
}

/// Left-aligned first `left` columns, right-aligned others, two spaces apart, indented
/// by two (a borderless comfy-table).
pub fn table(headers: &[&str], rows: &[Vec<String>], left: usize) -> String {
    let mut t = comfy_table::Table::new();
    t.load_style(comfy_table::presets::NOTHING)
        .set_header(headers.to_vec())
        .add_rows(rows.iter().map(|r| r.iter().take(headers.len())));
    for (i, column) in t.column_iter_mut().enumerate() {
        // One space each side, and one more before the first column: two between columns.
        column.set_padding((if i == 0 { 2 } else { 1 }, 1));
        column.set_cell_alignment(if i < left {
            comfy_table::CellAlignment::Left
        } else {
            comfy_table::CellAlignment::Right
        });
    }
    let mut out = t.trim_fmt();
    out.push('\n');
    out
}

fn opt_us(x: Option<f64>) -> String {
    x.map_or("-".into(), fmt_us)
}

fn machine_line(m: &Machine) -> String {
    let mem = m
        .memory_mib
        .map_or(String::new(), |v| format!(", {:.0} GiB", v as f64 / 1024.0));
    let commit = match (&m.git_commit, m.git_dirty) {
        (Some(c), Some(true)) => format!(", commit {c} + local changes"),
        (Some(c), _) => format!(", commit {c}"),
        _ => String::new(),
    };
    format!(
        "{}, {} cores{mem}, Linux {} ({}), {}, {} build{commit}, load {:.2} {:.2} {:.2} at start",
        m.cpu,
        m.cores,
        m.kernel,
        m.os,
        m.rustc,
        m.profile,
        m.load_avg[0],
        m.load_avg[1],
        m.load_avg[2]
    )
}

fn render_costs(out: &mut String, c: &HopCosts) {
    let _ = writeln!(
        out,
        "  what a floe hop pays beyond raw iceoryx2 in poll mode (one process, ns): notify + drain {:.0}, try_wait on an empty listener {:.0} (every poll; {:.0} with event_id_max_value 0), yield {:.0}",
        c.notify_and_drain_ns, c.try_wait_empty_ns, c.try_wait_empty_ns_one_event_id, c.yield_ns
    );
}

fn render_ipc(out: &mut String, rows: &[IpcRow]) {
    let _ = writeln!(
        out,
        "\nIPC: one hop between two processes; one-way latency = ping-pong round trip / 2, us, p50 / p99 / p99.9"
    );
    let _ = writeln!(
        out,
        "  receiver \"no read\": the sender writes every byte once, the receiver does not read them (as iceoryx2's own benchmark)"
    );
    let _ = writeln!(
        out,
        "  receiver \"reads\": the receiver also reads every byte; poll = spin with a yield between polls, event = sleep until woken"
    );
    let rounds = rows.first().map_or(0, |r| r.round_trips);
    let _ = writeln!(out, "  {rounds} round trips per cell after warm-up");
    let mut t = Vec::new();
    for p in Payload::ALL {
        for m in Mode::ALL {
            for read in [false, true] {
                let mut r = vec![
                    format!("{} B {}", p.bytes(), p.short()),
                    m.name().to_string(),
                    if read { "reads" } else { "no read" }.to_string(),
                ];
                let mut any = false;
                for tr in Transport::ALL {
                    r.push(match row(rows, tr, m, p, read) {
                        Some(x) => {
                            any = true;
                            format!(
                                "{} / {} / {}",
                                fmt_us(x.p50_us),
                                fmt_us(x.p99_us),
                                fmt_us(x.p999_us)
                            )
                        }
                        None => "-".into(),
                    });
                }
                if any {
                    t.push(r);
                }
            }
        }
    }
    out.push_str(&table(
        &[
            "payload", "mode", "receiver", "floe", "iceoryx2", "uds", "tcp",
        ],
        &t,
        3,
    ));
    let _ = writeln!(
        out,
        "  floe / iceoryx2 at p50 (no read): the overhead floe's ports add to raw iceoryx2"
    );
    let mut t = Vec::new();
    for p in Payload::ALL {
        let mut r = vec![format!("{} B", p.bytes())];
        for m in Mode::ALL {
            for read in [false, true] {
                r.push(fmt_ratio(p50_over_iceoryx2(
                    rows,
                    Transport::Floe,
                    m,
                    p,
                    read,
                )));
            }
        }
        for m in Mode::ALL {
            r.push(fmt_ratio(p50_over_iceoryx2(
                rows,
                Transport::Uds,
                m,
                p,
                false,
            )));
            r.push(fmt_ratio(p50_over_iceoryx2(
                rows,
                Transport::Tcp,
                m,
                p,
                false,
            )));
        }
        t.push(r);
    }
    out.push_str(&table(
        &[
            "p50 ratios",
            "floe/iox poll",
            "(reads)",
            "floe/iox event",
            "(reads)",
            "uds/iox poll",
            "tcp/iox poll",
            "uds/iox event",
            "tcp/iox event",
        ],
        &t,
        1,
    ));
}

fn e2e_row(name: &str, e: Option<&E2e>, hop: Option<f64>) -> Vec<String> {
    match e {
        Some(e) => vec![
            name.into(),
            fmt_us(e.p50),
            fmt_us(e.p99),
            fmt_us(e.max),
            e.samples.to_string(),
            opt_us(hop),
            fmt_ratio(hop.and_then(|h| ratio(e.p50, h))),
        ],
        None => vec![name.into(), "-".into()],
    }
}

fn render_pipeline(out: &mut String, p: &PipelineFigures) {
    let _ = writeln!(
        out,
        "\nPipeline: floe-sim + floe-drive + floe-slam + floe-policy as processes ({}, policy {})",
        p.scenario, p.policy
    );
    let mut t = Vec::new();
    for (name, l) in [
        ("lockstep, event", &p.lockstep_event),
        ("lockstep, poll", &p.lockstep_poll),
        ("pinned, event", &p.lockstep_event_pinned),
        ("pinned, poll", &p.lockstep_poll_pinned),
    ] {
        if let Some(l) = l {
            t.push(vec![
                name.to_string(),
                fmt_rate(l.ticks_per_s),
                format!(
                    "{} ticks of {} episodes in {:.2} s (the first episode untimed); tick's chain p50 {} us{}",
                    l.timed_ticks,
                    l.episodes.saturating_sub(1),
                    l.timed_s,
                    fmt_us(l.e2e_us.p50),
                    if l.runs_ticks_per_s.len() > 1 {
                        let all: Vec<String> =
                            l.runs_ticks_per_s.iter().map(|r| fmt_rate(*r)).collect();
                        format!("; median of {} runs: {}", all.len(), all.join(", "))
                    } else {
                        String::new()
                    }
                ),
            ]);
        }
    }
    if let Some(x) = p.lockstep_ticks_per_s_in_process {
        t.push(vec![
            "in one process".to_string(),
            fmt_rate(x),
            "the same episodes' step functions composed without IPC (floe_pipeline), one thread"
                .into(),
        ]);
    }
    if !t.is_empty() {
        out.push_str(&table(&["", "ticks/s", ""], &t, 1));
    }
    if let Some(pin) = &p.pinning {
        let _ = writeln!(out, "  pinned: {}", pin.describe());
    }
    if let (Some(one), Some(far)) = (
        p.lockstep_ticks_per_s_in_process,
        p.in_process_far_cells_us_per_tick,
    ) && one > 0.0
    {
        let _ = writeln!(out, "  {}", critical_path_line(1e6 / one, far));
    }
    if let (Some(ipc), Some(one)) = (p.lockstep_ticks_per_s, p.lockstep_ticks_per_s_in_process)
        && ipc > 0.0
        && one > 0.0
    {
        let _ = writeln!(
            out,
            "  per tick: {} us as processes, {} us of it computing; processes, waking and IPC add {} us",
            fmt_us(1e6 / ipc),
            fmt_us(1e6 / one),
            fmt_us(1e6 / ipc - 1e6 / one)
        );
    }
    let _ = writeln!(
        out,
        "  realtime x{}: scan published -> wheel command received by floe-sim ({} IPC hops + compute), us",
        p.realtime_speed, p.chain_hops
    );
    let t = vec![
        e2e_row("event", p.e2e_us.event.as_ref(), p.hop_p50_us),
        e2e_row("poll", p.e2e_us.poll.as_ref(), p.hop_p50_us_poll),
    ];
    out.push_str(&table(
        &["", "p50", "p99", "max", "samples", "1 hop p50", "p50 / hop"],
        &t,
        1,
    ));
    let _ = writeln!(
        out,
        "  (1 hop = floe, 1480 B scan, no read, same run; the ideal chain is {} hops plus the tick's compute)",
        CHAIN_HOPS
    );
    if let Some(one) = p.lockstep_ticks_per_s_in_process.filter(|x| *x > 0.0) {
        let compute = 1e6 / one;
        for (name, e, hop) in [
            ("event", &p.e2e_us.event, p.hop_p50_us),
            ("poll", &p.e2e_us.poll, p.hop_p50_us_poll),
        ] {
            if let (Some(e), Some(hop)) = (e, hop.filter(|h| *h > 0.0)) {
                let rest = e.p50 - compute;
                let _ = writeln!(
                    out,
                    "  {name}: p50 {} us = about {} us of compute (a tick in one process) + {} us, i.e. {:.1} hops' worth",
                    fmt_us(e.p50),
                    fmt_us(compute),
                    fmt_us(rest),
                    rest / hop
                );
            }
        }
    }
}

/// What a tick in one process costs, and what of it the processes have on the critical path
/// (all of it but SLAM-lite's far cells, which floe-slam traces while the others go on).
fn critical_path_line(tick_us: f64, far_us: f64) -> String {
    let critical = (tick_us - far_us).max(0.0);
    format!(
        "in one process a tick computes {} us, {} us of it SLAM-lite's far cells; the other {} us are the critical path as processes: at most {} ticks/s with no IPC cost",
        fmt_us(tick_us),
        fmt_us(far_us),
        fmt_us(critical),
        if critical > 0.0 {
            fmt_rate(1e6 / critical)
        } else {
            "-".into()
        }
    )
}

fn render_memory(out: &mut String, m: &[MemoryRow]) {
    let _ = writeln!(
        out,
        "\nMemory and heap allocations per tick (lockstep, event-driven, after a 5-tick warm-up)"
    );
    let t: Vec<Vec<String>> = m
        .iter()
        .map(|r| {
            vec![
                r.process.clone(),
                r.rss_kib
                    .map_or("-".into(), |k| format!("{:.1} MiB", k as f64 / 1024.0)),
                format!("{:.2}", r.allocs_per_tick),
                format!("{:.2}", r.iceoryx2_allocs_per_tick),
                format!("{:.4}", r.floe_allocs_per_tick),
                format!("{} in {} ticks", r.floe_allocations, r.ticks),
                r.cpu_us_per_tick
                    .map_or("-".into(), |us| format!("{us:.1} us")),
            ]
        })
        .collect();
    out.push_str(&table(
        &[
            "process",
            "resident",
            "allocs/tick",
            "inside iceoryx2/tick",
            "floe's own/tick",
            "floe's own",
            "CPU/tick",
        ],
        &t,
        1,
    ));
    let _ = writeln!(
        out,
        "  measured: each allocation counts as inside iceoryx2 (made during an iceoryx2 call) or floe's own (made anywhere else)"
    );
    let _ = writeln!(
        out,
        "  CPU/tick: the CPU time of the process's loop thread while counting (/proc/thread-self/schedstat) over its ticks: compute and wake-ups, not waiting"
    );
}

/// The human-readable report.
pub fn render(r: &Report) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "floe bench {} ({} run of {:.0} s, {})",
        r.section,
        if r.quick { "quick" } else { "full" },
        r.duration_s,
        r.machine.date_utc
    );
    let _ = writeln!(out, "machine: {}", machine_line(&r.machine));
    if !r.others_cpu_pct.is_empty() {
        let parts: Vec<String> = r
            .others_cpu_pct
            .iter()
            .map(|(k, v)| format!("{k} {v:.0}%"))
            .collect();
        let _ = writeln!(
            out,
            "other processes' share of the CPUs while each section ran: {}",
            parts.join(", ")
        );
    }
    if r.machine.profile != "release" {
        let _ = writeln!(
            out,
            "WARNING: a {} build; figures are not representative (cargo build --release)",
            r.machine.profile
        );
    }
    if let Some(rows) = &r.ipc {
        render_ipc(&mut out, rows);
    }
    if let Some(c) = &r.ipc_costs {
        render_costs(&mut out, c);
    }
    if let Some(p) = &r.pipeline {
        render_pipeline(&mut out, p);
    }
    if let Some(m) = &r.memory {
        render_memory(&mut out, m);
    }
    if let Some(s) = &r.sim {
        let _ = writeln!(
            out,
            "\nSim ({}, {} actions, {} steps)",
            s.scenario, s.actions, s.steps
        );
        let t = vec![
            vec![
                "Env::step with observation".into(),
                fmt_rate(s.steps_per_s),
                "steps/s".into(),
                String::new(),
            ],
            vec![
                "bare ray casts of the same 24 beams".into(),
                fmt_rate(s.scans_per_s_bare),
                "scans/s".into(),
                format!(
                    "Env::step costs {} a bare scan",
                    fmt_ratio(ratio(s.scans_per_s_bare, s.steps_per_s))
                ),
            ],
            vec![
                "World::scan, 360 beams (floe-sim's scan, one fan cast)".into(),
                fmt_rate(s.scan360_per_s),
                "scans/s".into(),
                String::new(),
            ],
            vec![
                "bare ray casts of the same 360 beams, one BVH walk each".into(),
                fmt_rate(s.scan360_per_s_bare),
                "scans/s".into(),
                format!(
                    "World::scan costs {} the bare rays",
                    fmt_ratio(ratio(s.scan360_per_s_bare, s.scan360_per_s))
                ),
            ],
        ];
        out.push_str(&table(&["", "", "", ""], &t, 1));
    }
    if let Some(p) = &r.policy {
        let _ = writeln!(out, "\nPolicy (DQN 28-64-64-5)");
        let t = vec![
            vec!["forward pass".into(), format!("{:.0} ns", p.forward_ns)],
            vec![
                "training step, batch 64".into(),
                p.train_step_us
                    .map_or(NO_TRAINER.to_string(), |v| format!("{} us", fmt_us(v))),
            ],
        ];
        out.push_str(&table(&["", ""], &t, 1));
        if p.train_step_us.is_some() {
            let _ = writeln!(out, "  training step: {}", p.train_step_note);
        }
    }
    if let Some(tr) = &r.train {
        let _ = writeln!(out, "\nTrain ({})", tr.source);
        let upd = |u: Option<f64>| u.map_or(NO_TRAINER.to_string(), fmt_rate);
        let t = vec![
            vec![
                "env steps/s".into(),
                fmt_rate(tr.env_steps_per_s_1core),
                fmt_rate(tr.env_steps_per_s_2core),
                fmt_ratio(ratio(tr.env_steps_per_s_2core, tr.env_steps_per_s_1core)),
            ],
            vec![
                "learner updates/s (batch 64)".into(),
                upd(tr.updates_per_s_1core),
                upd(tr.updates_per_s_2core),
                match (tr.updates_per_s_1core, tr.updates_per_s_2core) {
                    (Some(a), Some(b)) => fmt_ratio(ratio(b, a)),
                    _ => "-".into(),
                },
            ],
            vec![
                "Env::step alone, random actions".into(),
                fmt_rate(tr.env_only_steps_per_s_1core),
                fmt_rate(tr.env_only_steps_per_s_2core),
                fmt_ratio(ratio(
                    tr.env_only_steps_per_s_2core,
                    tr.env_only_steps_per_s_1core,
                )),
            ],
        ];
        out.push_str(&table(&["", "1 core", "2 cores", "2 / 1"], &t, 1));
    }
    if let Some(v) = &r.view {
        let _ = writeln!(
            out,
            "\nLive view: floe view + one Foxglove client subscribed to every channel, realtime x1, {} x {:.0} s episodes with and without, interleaved",
            v.stack.pairs, v.stack.episode_s
        );
        let t = vec![
            with_without_row(&v.stack),
            vec![
                "floe-view CPU, % of one core (median)".into(),
                "-".into(),
                format!("{:.1}", v.view_cpu_pct_median),
                "-".into(),
            ],
        ];
        out.push_str(&table(&["", "without", "with", "with / without"], &t, 1));
        let t = vec![
            vec![
                "scan: stamp -> handed to the server".into(),
                fmt_us(v.scan_to_send_p50_us),
                fmt_us(v.scan_to_send_p99_us),
                "-".into(),
            ],
            vec![
                "scan: stamp -> received by the client".into(),
                fmt_us(v.scan_to_client.p50_us),
                fmt_us(v.scan_to_client.p99_us),
                v.scan_to_client.samples.to_string(),
            ],
            vec![
                "grid (64 KiB, 2 Hz): stamp -> received by the client".into(),
                fmt_us(v.grid_to_client.p50_us),
                fmt_us(v.grid_to_client.p99_us),
                v.grid_to_client.samples.to_string(),
            ],
        ];
        out.push_str(&table(
            &["message latency, us", "p50", "p99", "messages"],
            &t,
            1,
        ));
    }
    if let Some(b) = &r.bridge {
        render_bridge(&mut out, b);
    }
    if !r.targets.is_empty() {
        let _ = writeln!(out, "\nTargets");
        let t: Vec<Vec<String>> = r
            .targets
            .iter()
            .map(|t| {
                let value = match (t.value, t.unit) {
                    (Some(v), "x") => fmt_ratio(Some(v)),
                    (Some(v), "/tick") => format!("{v:.4}/tick"),
                    (Some(v), u) => format!("{} {u}", fmt_rate(v)),
                    (None, _) => "not measured".into(),
                };
                vec![
                    match t.met {
                        Some(true) => "met".into(),
                        Some(false) => "MISSED".into(),
                        None => "-".into(),
                    },
                    t.name.clone(),
                    value,
                    format!("goal {}{}", t.goal, if t.unit == "x" { "x" } else { "" }),
                ]
            })
            .collect();
        out.push_str(&table(&["", "", "", ""], &t, 2));
    }
    out
}

/// The table row of the stack's e2e latency without and with a tool, and their ratio.
fn with_without_row(s: &crate::pipeline::Interleaved) -> Vec<String> {
    vec![
        "stack e2e p50 / p99, us (median of episodes)".into(),
        format!(
            "{} / {}",
            fmt_us(s.e2e_p50_without_us),
            fmt_us(s.e2e_p99_without_us)
        ),
        format!(
            "{} / {}",
            fmt_us(s.e2e_p50_with_us),
            fmt_us(s.e2e_p99_with_us)
        ),
        fmt_ratio(ratio(s.e2e_p50_with_us, s.e2e_p50_without_us)),
    ]
}

fn render_bridge(out: &mut String, b: &crate::bridge::BridgeFigures) {
    let _ = writeln!(
        out,
        "\nAcross machines: two floe bridges (export, mirror) over loopback TCP, beside one iceoryx2 hop from the same publications"
    );
    let row = |what: &str, iox: &crate::stats::Quantiles, zb: &crate::stats::Quantiles| {
        vec![
            what.to_string(),
            format!("{} / {}", fmt_us(iox.p50_us), fmt_us(iox.p99_us)),
            format!("{} / {}", fmt_us(zb.p50_us), fmt_us(zb.p99_us)),
            fmt_ratio(ratio(zb.p50_us, iox.p50_us)),
            zb.samples.to_string(),
        ]
    };
    let t = vec![
        row(
            "scan (1,480 B, 50 Hz)",
            &b.scan_iceoryx2,
            &b.scan_through_bridges,
        ),
        row(
            "grid (64 KiB, 10 Hz)",
            &b.grid_iceoryx2,
            &b.grid_through_bridges,
        ),
    ];
    out.push_str(&table(
        &[
            "stamp -> received, us",
            "iceoryx2 p50 / p99",
            "bridges p50 / p99",
            "p50 ratio",
            "samples",
        ],
        &t,
        1,
    ));
    let _ = writeln!(
        out,
        "The stack at realtime x1, {} x {:.0} s episodes without and with the bridges (every topic exported and mirrored), interleaved",
        b.stack.pairs, b.stack.episode_s
    );
    let t = vec![with_without_row(&b.stack)];
    out.push_str(&table(&["", "without", "with", "with / without"], &t, 1));
    let t = vec![vec![
        "CPU, % of one core (median)".into(),
        format!("{:.1}", b.exporter_cpu_pct_median),
        format!("{:.1}", b.mirror_cpu_pct_median),
    ]];
    out.push_str(&table(&["", "exporter", "mirror"], &t, 1));
    let t: Vec<Vec<String>> = b
        .throughput
        .iter()
        .map(|p| {
            vec![
                format!("{:.0}", p.rate_hz),
                p.sent.to_string(),
                p.received.to_string(),
                format!("{:.1}", p.delivered_pct),
            ]
        })
        .collect();
    out.push_str(&table(
        &["scans/s sent", "sent", "arrived", "delivered %"],
        &t,
        1,
    ));
    let _ = writeln!(
        out,
        "drops start at: {}",
        b.drops_from_hz
            .map_or("none up to the highest rate".to_string(), |r| format!(
                "{r:.0} scans/s"
            ))
    );
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    fn ipc_row(t: Transport, m: Mode, p: Payload, read: bool, p50: f64) -> IpcRow {
        IpcRow {
            transport: t,
            mode: m,
            payload_bytes: p.bytes(),
            payload: p.label(),
            read,
            p50_us: p50,
            p99_us: p50 * 2.0,
            p999_us: p50 * 3.0,
            max_us: p50 * 10.0,
            mean_us: p50,
            round_trips: 100,
        }
    }

    fn machine() -> Machine {
        Machine {
            cpu: "Test CPU".into(),
            cores: 2,
            kernel: "6.1".into(),
            os: "Test OS".into(),
            rustc: "rustc 1.95.0".into(),
            profile: "release".into(),
            date_utc: "2026-01-01T00:00:00Z".into(),
            hostname: "h".into(),
            load_avg: [0.1, 0.2, 0.3],
            memory_mib: Some(24 * 1024),
            floe_version: "0.1.0",
            git_commit: Some("abc1234".into()),
            git_dirty: Some(false),
        }
    }

    /// A small report of every kind of figure (also for the plots' tests).
    pub(crate) fn report() -> Report {
        let ipc = vec![
            ipc_row(Transport::Floe, Mode::Poll, Payload::Scan, false, 1.1),
            ipc_row(Transport::Iceoryx2, Mode::Poll, Payload::Scan, false, 1.0),
            ipc_row(Transport::Iceoryx2, Mode::Poll, Payload::Grid, false, 2.0),
            ipc_row(Transport::Uds, Mode::Poll, Payload::Grid, false, 30.0),
        ];
        let mut r = Report {
            schema: SCHEMA,
            machine: machine(),
            quick: true,
            section: "all".into(),
            duration_s: 42.0,
            ipc: Some(ipc),
            pipeline: Some(PipelineFigures {
                lockstep_ticks_per_s: Some(6000.0),
                lockstep_ticks_per_s_poll: None,
                lockstep_ticks_per_s_in_process: Some(7000.0),
                in_process_far_cells_us_per_tick: Some(40.0),
                lockstep_ticks_per_s_pinned: None,
                lockstep_ticks_per_s_poll_pinned: Some(8500.0),
                e2e_us: E2eModes {
                    event: Some(E2e {
                        p50: 100.0,
                        p99: 200.0,
                        max: 900.0,
                        samples: 10,
                        ticks: 11,
                    }),
                    poll: None,
                },
                hop_p50_us: Some(20.0),
                hop_p50_us_poll: None,
                chain_hops: CHAIN_HOPS,
                lockstep_event: None,
                lockstep_poll: None,
                lockstep_event_pinned: None,
                lockstep_poll_pinned: None,
                pinning: floe_launch::rt::Pinning::for_cpus(&[0, 1]),
                scenario: "paper-case1",
                policy: "dwa",
                realtime_speed: 20.0,
            }),
            sim: None,
            policy: Some(PolicyFigures {
                forward_ns: 800.0,
                train_step_us: None,
                train_step_note: NO_TRAINER,
            }),
            train: None,
            view: None,
            bridge: None,
            memory: Some(vec![MemoryRow {
                process: "floe-sim".into(),
                rss_kib: Some(4096),
                allocs_per_tick: 5.0,
                floe_allocs_per_tick: 0.0,
                iceoryx2_allocs_per_tick: 5.0,
                ticks: 100,
                loans: 500,
                waitset_wakeups: 0,
                allocations: 500,
                iceoryx2_allocations: 500,
                floe_allocations: 0,
                cpu_us_per_tick: Some(12.5),
            }]),
            ipc_costs: None,
            others_cpu_pct: BTreeMap::from([("ipc".to_string(), 12.5)]),
            targets: Vec::new(),
        };
        r.targets = targets(&r);
        r
    }

    #[test]
    fn json_has_the_issue_shape() {
        let v = serde_json::to_value(report()).unwrap();
        for k in [
            "machine", "ipc", "pipeline", "sim", "policy", "train", "memory",
        ] {
            assert!(v.get(k).is_some(), "missing {k}: {v}");
        }
        let row = &v["ipc"][0];
        for k in [
            "transport",
            "mode",
            "payload_bytes",
            "p50_us",
            "p99_us",
            "p999_us",
            "read",
        ] {
            assert!(row.get(k).is_some(), "ipc row without {k}: {row}");
        }
        assert_eq!(row["transport"], "floe");
        assert_eq!(row["mode"], "poll");
        assert_eq!(row["payload_bytes"], 1480);
        assert_eq!(v["ipc"][1]["transport"], "iceoryx2");
        let p = &v["pipeline"];
        assert_eq!(p["lockstep_ticks_per_s"], 6000.0);
        assert_eq!(p["e2e_us"]["event"]["p50"], 100.0);
        assert!(p["e2e_us"]["poll"].is_null());
        assert_eq!(p["hop_p50_us"], 20.0);
        assert!(v["sim"].is_null(), "sections not run are null");
        assert_eq!(v["policy"]["forward_ns"], 800.0);
        assert!(v["policy"]["train_step_us"].is_null());
        let m = &v["memory"][0];
        for k in [
            "process",
            "rss_kib",
            "allocs_per_tick",
            "floe_allocs_per_tick",
            "cpu_us_per_tick",
        ] {
            assert!(m.get(k).is_some(), "memory row without {k}");
        }
        for k in ["cpu", "cores", "kernel", "rustc", "date_utc"] {
            assert!(v["machine"].get(k).is_some(), "machine without {k}");
        }
    }

    #[test]
    fn targets_are_judged() {
        let r = report();
        let find = |name: &str| r.targets.iter().find(|t| t.name.contains(name)).unwrap();
        let floe = find("1480 B, poll");
        assert!((floe.value.unwrap() - 1.1).abs() < 1e-9);
        assert_eq!(floe.met, Some(true));
        assert_eq!(find("232 B, poll").met, None, "not measured");
        let mut only_sim = r.clone();
        only_sim.ipc = None;
        only_sim.pipeline = None;
        only_sim.memory = None;
        assert!(
            targets(&only_sim).is_empty(),
            "no targets for sections not run"
        );
        let uds = find("Unix socket");
        assert_eq!(uds.value, Some(15.0));
        assert_eq!(uds.met, Some(true));
        assert_eq!(find("lockstep").met, Some(true));
        assert_eq!(find("busy-poll, pinned").met, Some(true));
        assert_eq!(find("one process").met, Some(false), "7000 < 8000");
        assert!(
            !r.targets
                .iter()
                .any(|t| t.name == "lockstep pipeline, busy-poll"),
            "not measured, not judged"
        );
        assert_eq!(find("floe-sim").met, Some(true));
    }

    #[test]
    fn the_critical_path_is_the_tick_without_the_far_cells() {
        assert_eq!(
            critical_path_line(150.0, 50.0),
            "in one process a tick computes 150 us, 50.0 us of it SLAM-lite's far cells; the other 100 us are the critical path as processes: at most 10,000 ticks/s with no IPC cost"
        );
        assert!(critical_path_line(10.0, 20.0).ends_with("at most - ticks/s with no IPC cost"));
    }

    #[test]
    fn table_aligns_columns() {
        let t = table(
            &["name", "value"],
            &[
                vec!["a".into(), "1".into()],
                vec!["long name".into(), "12,345".into()],
            ],
            1,
        );
        let lines: Vec<&str> = t.lines().collect();
        assert_eq!(lines[0], "  name        value");
        assert_eq!(lines[1], "  a               1");
        assert_eq!(lines[2], "  long name  12,345");
    }

    #[test]
    fn rendering_mentions_every_section_it_has() {
        let text = render(&report());
        for s in [
            "machine: Test CPU, 2 cores",
            "IPC:",
            "1.10 / 2.20 / 3.30",
            "Pipeline:",
            "Memory",
            "Policy",
            "n/a (trainer not built yet)",
            "Targets",
            "ipc 12%",
            "in one process",
        ] {
            assert!(text.contains(s), "no {s:?} in\n{text}");
        }
        assert!(!text.contains("\nSim ("), "sim was not run");
    }
}
