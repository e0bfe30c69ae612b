//! `floe bench --plots DIR`: the report as pictures. `latency.png`: one-way latency
//! percentiles per transport and payload size on a log scale, both modes; `lockstep.png`:
//! lockstep ticks per second per mode against the same step functions in one process (the
//! compute bound) and the target. Each is drawn only when its section ran.

use std::path::{Path, PathBuf};

use viz::chart::{BarChart, PercentileChart, Reference};
use viz::{LineStyle, Rendered, Rgba};

use crate::ipc::{IpcRow, Mode, Payload, Transport};
use crate::report::{LOCKSTEP_MIN, PipelineFigures, Report};

/// "Intel Xeon, 2 cores, 2026-12-13T07:33:54Z, release build".
fn machine(r: &Report) -> String {
    let m = &r.machine;
    format!(
        "{}, {} cores, {}, {} build",
        m.cpu, m.cores, m.date_utc, m.profile
    )
}

/// The IPC percentiles, receiver not reading (as iceoryx2's own benchmark measures).
pub fn latency_chart(r: &Report, rows: &[IpcRow]) -> PercentileChart {
    let modes = [(Mode::Poll, Rgba::BLUE), (Mode::Event, Rgba::ORANGE)];
    let values = Payload::ALL
        .iter()
        .map(|p| {
            modes
                .iter()
                .map(|(m, _)| {
                    Transport::ALL
                        .iter()
                        .map(|t| {
                            rows.iter()
                                .find(|row| row.is(*t, *m, *p, false))
                                .map(|row| [row.p50_us, row.p99_us, row.p999_us])
                        })
                        .collect()
                })
                .collect()
        })
        .collect();
    let rounds = rows.first().map_or(0, |r| r.round_trips);
    PercentileChart {
        title: "One IPC hop between two processes: one-way latency".into(),
        subtitle: Some(format!(
            "round trip / 2, receiver not reading, {rounds} round trips per cell; {}",
            machine(r)
        )),
        panels: Payload::ALL
            .iter()
            .map(|p| format!("{} B {}", p.bytes(), p.short()))
            .collect(),
        categories: Transport::ALL
            .iter()
            .map(|t| t.name().to_string())
            .collect(),
        series: modes
            .iter()
            .map(|(m, c)| {
                let what = match m {
                    Mode::Poll => "busy-poll",
                    Mode::Event => "event-driven (woken)",
                };
                (what.to_string(), *c)
            })
            .collect(),
        values,
        y_desc: "one-way latency (us, log scale)".into(),
        panel_size: (330, 420),
    }
}

/// Lockstep ticks per second per mode, with the one-process bound and the target.
pub fn lockstep_chart(r: &Report, p: &PipelineFigures) -> BarChart {
    let top = [
        p.lockstep_ticks_per_s,
        p.lockstep_ticks_per_s_poll,
        p.lockstep_ticks_per_s_in_process,
        p.lockstep_ticks_per_s_pinned,
        p.lockstep_ticks_per_s_poll_pinned,
    ]
    .into_iter()
    .flatten()
    .chain([LOCKSTEP_MIN])
    .fold(0.0f64, f64::max);
    let mut references = Vec::new();
    if let Some(bound) = p.lockstep_ticks_per_s_in_process {
        references.push(Reference {
            label: format!(
                "same step functions in one process, one thread: {}",
                viz::chart::number(bound.round())
            ),
            value: bound,
            style: LineStyle::dashed(Rgba::RED, 2.0),
        });
    }
    references.push(Reference {
        label: format!("target, event-driven: {}", viz::chart::number(LOCKSTEP_MIN)),
        value: LOCKSTEP_MIN,
        style: LineStyle::dashed(Rgba::GREY, 1.5),
    });
    let mut groups = vec![(
        "floe-sim + floe-drive + floe-slam + floe-policy".to_string(),
        Rgba::BLUE,
    )];
    let mut values = vec![vec![p.lockstep_ticks_per_s, p.lockstep_ticks_per_s_poll]];
    if let Some(pin) = &p.pinning {
        groups.push((format!("pinned: {}", pin.describe()), Rgba::GREEN));
        values.push(vec![
            p.lockstep_ticks_per_s_pinned,
            p.lockstep_ticks_per_s_poll_pinned,
        ]);
    }
    BarChart {
        title: "Lockstep through the four processes: ticks per second".into(),
        subtitle: Some(format!(
            "{} with policy {}, the median of {} runs per mode; {}",
            p.scenario,
            p.policy,
            p.lockstep_event
                .as_ref()
                .map_or(0, |l| l.runs_ticks_per_s.len()),
            machine(r)
        )),
        categories: vec!["event-driven".into(), "busy-poll".into()],
        groups,
        values,
        y_desc: "ticks per second".into(),
        y_range: 0.0..(top * 1.15),
        references,
        value_label: |v| viz::chart::number(v.round()),
        size: (520, 420),
    }
}

/// Draws what `report` measured into `dir`; returns the files with what they show.
pub fn write(report: &Report, dir: &Path) -> Result<Vec<(PathBuf, Rendered)>, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let mut drawn = Vec::new();
    if let Some(rows) = report.ipc.as_deref().filter(|r| !r.is_empty()) {
        drawn.push((
            dir.join("latency.png"),
            latency_chart(report, rows)
                .render()
                .map_err(|e| e.to_string())?,
        ));
    }
    if let Some(p) = &report.pipeline {
        drawn.push((
            dir.join("lockstep.png"),
            lockstep_chart(report, p)
                .render()
                .map_err(|e| e.to_string())?,
        ));
    }
    for (path, r) in &drawn {
        r.save(path).map_err(|e| e.to_string())?;
    }
    Ok(drawn)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_section_that_ran_is_drawn_with_its_legend() {
        let dir = tempfile::tempdir().unwrap();
        let mut report = crate::report::tests::report();
        let drawn = write(&report, dir.path()).unwrap();
        let names: Vec<String> = drawn
            .iter()
            .map(|(p, _)| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, ["latency.png", "lockstep.png"]);
        for (path, r) in &drawn {
            let bytes = std::fs::read(path).unwrap();
            assert_eq!(viz::png_size(&bytes), Some((r.width, r.height)), "{path:?}");
        }
        assert_eq!(
            drawn[0].1.legend,
            [
                "busy-poll",
                "event-driven (woken)",
                "p50 (dot)",
                "p99 (tick)",
                "p99.9 (ring; a line joins p50 to p99.9)"
            ]
        );
        assert_eq!(
            drawn[1].1.legend,
            [
                "floe-sim + floe-drive + floe-slam + floe-policy",
                "pinned: floe-slam on CPU 1, floe-sim, floe-drive and floe-policy on CPU 0",
                "same step functions in one process, one thread: 7,000",
                "target, event-driven: 5,000",
            ]
        );
        report.pipeline = None;
        let again = tempfile::tempdir().unwrap();
        let drawn = write(&report, again.path()).unwrap();
        assert_eq!(drawn.len(), 1);
        assert!(!again.path().join("lockstep.png").exists());
    }
}
