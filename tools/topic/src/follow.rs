//! Following one topic: [`open_tap`] checks the tap options and opens the tap (waiting for
//! the topic with `--wait`), [`pump`] polls it until the command is done.
//!
//! ```
//! use floe_topic::cli::TapOpts;
//! use floe_topic::follow::check_tap_opts;
//! let o = TapOpts { topic: "scan".into(), wait: false, duration: Some(-1.0), poll_ms: 1.0 };
//! assert_eq!(check_tap_opts(&o).unwrap_err().to_string(), "--duration must be positive, got -1");
//! ```

use std::time::{Duration, Instant};

use floe_runtime::Shutdown;
use shared_types::{FloeNode, Namespace, ServicePath, Topic, monotonic_ns};

use crate::cli::TapOpts;
use crate::error::CommandError;
use crate::tap::{self, RawTap, SampleView, Tap, TapError};

/// The topic of `o`, once its poll period and duration are checked.
pub fn check_tap_opts(o: &TapOpts) -> Result<Topic, CommandError> {
    let topic = o.topic.parse::<Topic>()?;
    if !(o.poll_ms.is_finite() && o.poll_ms > 0.0 && o.poll_ms <= 1000.0) {
        return Err(CommandError::PollMs(o.poll_ms));
    }
    if let Some(d) = o.duration
        && !(d.is_finite() && d > 0.0)
    {
        return Err(CommandError::Duration(d));
    }
    Ok(topic)
}

/// Opens the tap (raw with `raw`), waiting for the topic with `--wait`; `None` if Ctrl-C
/// came while waiting.
pub fn open_tap(
    node: &FloeNode,
    ns: Namespace,
    o: &TapOpts,
    raw: bool,
    shutdown: &Shutdown,
) -> Result<Option<Box<dyn Tap>>, CommandError> {
    let topic = check_tap_opts(o)?;
    let path = ServicePath { ns, topic };
    let mut announced = false;
    let give_up = o
        .duration
        .map(|d| Instant::now() + Duration::from_secs_f64(d));
    loop {
        let r: Result<Box<dyn Tap>, TapError> = if raw {
            RawTap::open(node, path).map(|t| Box::new(t) as Box<dyn Tap>)
        } else {
            tap::open_typed(node, path, true)
        };
        match r {
            Ok(t) => return Ok(Some(t)),
            Err(TapError::NoSuchTopic { .. }) if o.wait => {
                if !announced {
                    eprintln!("floe topic: waiting for topic {path} to appear");
                    announced = true;
                }
                if shutdown.requested() {
                    return Ok(None);
                }
                if give_up.is_some_and(|g| Instant::now() >= g) {
                    return Err(CommandError::TopicDidNotAppear {
                        path,
                        duration_s: o.duration.unwrap_or(0.0),
                    });
                }
                std::thread::sleep(Duration::from_millis(50));
            }
            Err(e) => return Err(e.into()),
        }
    }
}

/// Polls `tap` until `sink` says stop, the duration ends or Ctrl-C; `tick` runs every
/// `interval` (for reports) and may say stop too. With `skip_history` the first batch (the
/// topic's history) is dropped. Returns whether it ended because `sink` or `tick` said so.
pub fn pump(
    tap: &mut dyn Tap,
    o: &TapOpts,
    shutdown: &Shutdown,
    interval: Option<Duration>,
    skip_history: bool,
    sink: &mut dyn FnMut(&dyn SampleView, u64) -> bool,
    tick: &mut dyn FnMut(&dyn Tap) -> bool,
) -> Result<bool, CommandError> {
    let start = Instant::now();
    let end = o.duration.map(|d| start + Duration::from_secs_f64(d));
    let poll = Duration::from_secs_f64(o.poll_ms * 1e-3);
    let mut next_tick = interval.map(|i| start + i);
    let mut first = skip_history;
    loop {
        let mut stop = false;
        if first {
            // The first batch may hold the topic's history (published before the tap
            // connected, delivered with the next fresh sample): statistics start after it.
            first = tap.drain(&mut |_| ())? == 0;
        } else {
            tap.drain(&mut |s| {
                if !stop {
                    stop = !sink(s, monotonic_ns());
                }
            })?;
        }
        if stop {
            return Ok(true);
        }
        let now = Instant::now();
        if let (Some(t), Some(i)) = (next_tick, interval)
            && now >= t
        {
            if !tick(tap) {
                return Ok(true);
            }
            next_tick = Some(t + i);
        }
        if shutdown.requested() || end.is_some_and(|e| now >= e) {
            return Ok(false);
        }
        std::thread::sleep(poll);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn opts(topic: &str, duration: Option<f64>, poll_ms: f64) -> TapOpts {
        TapOpts {
            topic: topic.into(),
            wait: false,
            duration,
            poll_ms,
        }
    }

    #[test]
    fn tap_options_are_checked() {
        assert_eq!(
            check_tap_opts(&opts("scan", None, 1.0)).unwrap(),
            Topic::Scan
        );
        assert!(matches!(
            check_tap_opts(&opts("nope", None, 1.0)),
            Err(CommandError::UnknownTopic(_))
        ));
        for poll in [0.0, -1.0, 1000.5, f64::NAN] {
            assert!(matches!(
                check_tap_opts(&opts("scan", None, poll)),
                Err(CommandError::PollMs(_))
            ));
        }
        assert_eq!(
            check_tap_opts(&opts("scan", None, 0.0))
                .unwrap_err()
                .to_string(),
            "--poll-ms must be within (0, 1000], got 0"
        );
        for d in [0.0, -2.0, f64::INFINITY] {
            assert!(matches!(
                check_tap_opts(&opts("scan", Some(d), 1.0)),
                Err(CommandError::Duration(_))
            ));
        }
    }
}
