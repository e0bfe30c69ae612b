//! `floe topic hz / delay / bw`: a report every `--interval` on one topic's rate, the age of
//! its samples, or its bandwidth, over a sliding window; as text or JSON lines.
//!
//! ```
//! use floe_topic::report::idle_line;
//! use shared_types::{Namespace, ServicePath, Topic};
//! let path = ServicePath { ns: Namespace::new("lab").unwrap(), topic: Topic::Scan };
//! assert_eq!(idle_line(path, 0, 0, false), format!("no samples on {path} yet"));
//! ```

use std::cell::RefCell;
use std::time::Duration;

use floe_runtime::Shutdown;
use serde_json::json;
use shared_types::{FloeNode, Namespace, ServicePath};

use crate::cli::StatOpts;
use crate::error::{CommandError, Ending};
use crate::follow::{open_tap, pump};
use crate::out_line;
use crate::stats::{Arrivals, Bandwidth, Rate, Summary, Values, human_bytes};
use crate::tap::{SampleView, Tap};

/// Which statistic a report shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StatKind {
    /// `hz`: rate and period.
    Hz,
    /// `delay`: age of the samples on arrival.
    Delay,
    /// `bw`: bandwidth and sample sizes.
    Bw,
}

/// Checks the window and the interval.
pub fn check_stat_opts(o: &StatOpts) -> Result<(), CommandError> {
    if o.window < 2 {
        return Err(CommandError::Window);
    }
    if !(o.interval.is_finite() && o.interval >= 0.01) {
        return Err(CommandError::Interval(o.interval));
    }
    Ok(())
}

/// The report of an interval without new samples.
pub fn idle_line(path: ServicePath, received: u64, missed: u64, json: bool) -> String {
    if json {
        json!({"topic": path.topic.name(), "samples": received, "missed": missed, "new": 0})
            .to_string()
    } else if received == 0 {
        format!("no samples on {path} yet")
    } else {
        format!("no new samples on {path}")
    }
}

/// The `hz` report.
pub fn hz_line(path: ServicePath, r: &Rate, missed: u64, json: bool) -> String {
    if json {
        let mut v = r.to_json();
        v["topic"] = path.topic.name().into();
        v["missed"] = missed.into();
        v.to_string()
    } else {
        format!(
            "average rate: {:.3} Hz\n\tmin: {:.4} s max: {:.4} s std dev: {:.5} s window: {} missed: {missed}",
            r.rate_hz, r.period_s.min, r.period_s.max, r.period_s.std, r.window
        )
    }
}

/// The `delay` report: ages from the header stamp (`a`) and from the origin scan (`oa`).
pub fn delay_line(path: ServicePath, a: &Summary, oa: &Summary, missed: u64, json: bool) -> String {
    if json {
        json!({
            "topic": path.topic.name(),
            "delay_mean_s": a.mean, "delay_min_s": a.min, "delay_max_s": a.max,
            "delay_std_s": a.std,
            "origin_delay_mean_s": oa.mean, "origin_delay_max_s": oa.max,
            "window": a.n, "missed": missed,
        })
        .to_string()
    } else {
        format!(
            "average delay: {:.6} s\n\tmin: {:.6} s max: {:.6} s std dev: {:.6} s window: {}\n\tfrom the origin scan: average {:.6} s max {:.6} s; missed: {missed}",
            a.mean, a.min, a.max, a.std, a.n, oa.mean, oa.max
        )
    }
}

/// The `bw` report.
pub fn bw_line(path: ServicePath, b: &Bandwidth, missed: u64, json: bool) -> String {
    if json {
        json!({
            "topic": path.topic.name(),
            "bytes_per_s": b.bytes_per_s,
            "size_mean": b.size.mean, "size_min": b.size.min, "size_max": b.size.max,
            "window": b.window, "missed": missed,
        })
        .to_string()
    } else {
        format!(
            "{}/s from {} samples\n\tmean: {} min: {} max: {}; missed: {missed}",
            human_bytes(b.bytes_per_s),
            b.window,
            human_bytes(b.size.mean),
            human_bytes(b.size.min),
            human_bytes(b.size.max),
        )
    }
}

/// The window of one report: arrivals and ages of the last `--window` samples.
struct Window {
    arrivals: Arrivals,
    age: Values,
    origin_age: Values,
    fresh: u64,
}

/// Taps the topic of `o` and prints a `kind` report every `--interval` until `--duration`,
/// Ctrl-C or a closed stdout.
pub fn stat(
    node: &FloeNode,
    ns: Namespace,
    o: &StatOpts,
    kind: StatKind,
    shutdown: &Shutdown,
) -> Result<Ending, CommandError> {
    check_stat_opts(o)?;
    let Some(tap) = open_tap(node, ns, &o.tap, false, shutdown)? else {
        return Ok(Ending::Interrupted);
    };
    stat_tap(tap, o, kind, shutdown)
}

/// Reports on an opened tap (a local one, or a remote one through Zenoh) every
/// `--interval` until `--duration`, Ctrl-C or a closed stdout.
pub fn stat_tap(
    mut tap: Box<dyn Tap>,
    o: &StatOpts,
    kind: StatKind,
    shutdown: &Shutdown,
) -> Result<Ending, CommandError> {
    check_stat_opts(o)?;
    let size = tap.payload_size();
    let state = RefCell::new(Window {
        arrivals: Arrivals::new(o.window),
        age: Values::new(o.window),
        origin_age: Values::new(o.window),
        fresh: 0,
    });
    let mut sink = |s: &dyn SampleView, now: u64| -> bool {
        let h = s.header();
        let mut st = state.borrow_mut();
        st.arrivals.push_seq(now, size, h.seq);
        st.age.push(now.saturating_sub(h.stamp_ns) as f64 * 1e-9);
        st.origin_age
            .push(now.saturating_sub(h.origin_stamp_ns) as f64 * 1e-9);
        st.fresh += 1;
        true
    };
    let json = o.json;
    let path = tap.path();
    let mut tick = |tap: &dyn Tap| -> bool {
        let mut st = state.borrow_mut();
        let Window {
            arrivals,
            age,
            origin_age,
            fresh,
        } = &mut *st;
        let missed = tap.missed();
        if std::mem::take(fresh) == 0 {
            return out_line(&idle_line(path, tap.received(), missed, json));
        }
        let line = match kind {
            StatKind::Hz => match arrivals.rate() {
                Some(r) => hz_line(path, &r, missed, json),
                None => return true,
            },
            StatKind::Delay => match (age.summary(), origin_age.summary()) {
                (Some(a), Some(oa)) => delay_line(path, &a, &oa, missed, json),
                _ => return true,
            },
            StatKind::Bw => match arrivals.bandwidth() {
                Some(b) => bw_line(path, &b, missed, json),
                None => return true,
            },
        };
        out_line(&line)
    };
    let closed = pump(
        tap.as_mut(),
        &o.tap,
        shutdown,
        Some(Duration::from_secs_f64(o.interval)),
        true,
        &mut sink,
        &mut tick,
    )?;
    Ok(if shutdown.requested() && !closed {
        Ending::Interrupted
    } else {
        Ending::Finished
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cli::TapOpts;
    use shared_types::Topic;

    fn path() -> ServicePath {
        ServicePath {
            ns: Namespace::new("lab").unwrap(),
            topic: Topic::Scan,
        }
    }

    #[test]
    fn options_are_checked() {
        let tap = TapOpts {
            topic: "scan".into(),
            wait: false,
            duration: None,
            poll_ms: 1.0,
        };
        let o = |window, interval| StatOpts {
            tap: tap.clone(),
            window,
            interval,
            json: false,
        };
        assert!(check_stat_opts(&o(2, 0.01)).is_ok());
        assert!(matches!(
            check_stat_opts(&o(1, 1.0)),
            Err(CommandError::Window)
        ));
        assert_eq!(
            check_stat_opts(&o(10, 0.001)).unwrap_err().to_string(),
            "--interval must be at least 0.01 s, got 0.001"
        );
        assert!(check_stat_opts(&o(10, f64::NAN)).is_err());
    }

    #[test]
    fn reports_read_from_the_window() {
        let mut a = Arrivals::new(10);
        for i in 0..5u64 {
            a.push_seq(i * 100_000_000, 1000, i);
        }
        let r = a.rate().unwrap();
        let line = hz_line(path(), &r, 0, false);
        assert!(
            line.starts_with("average rate: 10.000 Hz\n\tmin: 0.1000 s"),
            "{line}"
        );
        let v: serde_json::Value = serde_json::from_str(&hz_line(path(), &r, 3, true)).unwrap();
        assert_eq!(
            (v["topic"].as_str(), v["missed"].as_u64()),
            (Some("scan"), Some(3))
        );
        let b = a.bandwidth().unwrap();
        assert!(bw_line(path(), &b, 0, false).contains(" from 5 samples\n\tmean: "));
        let s = Summary::of([0.5, 1.5].into_iter()).unwrap();
        let d = delay_line(path(), &s, &s, 1, false);
        assert!(
            d.starts_with("average delay: 1.000000 s\n\tmin: 0.500000 s"),
            "{d}"
        );
        let v: serde_json::Value =
            serde_json::from_str(&delay_line(path(), &s, &s, 1, true)).unwrap();
        assert_eq!(v["window"], 2);
    }

    #[test]
    fn idle_reports() {
        assert_eq!(
            idle_line(path(), 5, 0, false),
            format!("no new samples on {}", path())
        );
        let v: serde_json::Value = serde_json::from_str(&idle_line(path(), 5, 1, true)).unwrap();
        assert_eq!(v["new"], 0);
    }
}
