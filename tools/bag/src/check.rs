//! Decoded samples checked as the stack's processes would take them: `floe replay` publishes
//! a recorded sample only if no floe process would refuse or misread it (a NaN pose, a grid
//! whose geometry does not fit its cells, an episode in a state that does not exist, ...).
//! A recording's contents are input like any other.
//!
//! ```
//! use std::any::Any;
//! use floe_bag::check::{Refused, check_sample};
//! use shared_types::{Pose2D, Topic};
//!
//! let mut odom = Pose2D::default();
//! assert!(check_sample(Topic::Odom, &odom as &dyn Any).is_ok());
//! odom.theta = f64::NAN;
//! assert!(matches!(check_sample(Topic::Odom, &odom as &dyn Any), Err(Refused::NotFinite { field: "theta", .. })));
//! ```

use std::any::Any;

use serde::Deserialize;
use shared_types::{
    ACTIONS, Action, EpisodeState, EpisodeStatus, GRID_CELLS, GRID_H, GRID_W, Goal, LaserScan,
    OccupancyGrid, People, Pose2D, Topic, WheelCommand, WheelTicks,
};

/// Why a decoded sample is not published.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Refused {
    /// A field that must be a finite number is not.
    #[error("{field} is {value}, not a finite number")]
    NotFinite {
        /// The field.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// A field is outside the values its consumers accept.
    #[error("{field} is {value}, outside {range}")]
    OutOfRange {
        /// The field.
        field: &'static str,
        /// Its value.
        value: f64,
        /// What is accepted.
        range: &'static str,
    },
    /// On the `foxglove.Grid` channel, a Foxglove field contradicts floe's grid fields.
    #[error("the grid's {field} is {value}, but its floe fields make it {expected}")]
    GridLayout {
        /// The Foxglove field.
        field: &'static str,
        /// Its value.
        value: f64,
        /// What floe's fields (`width`, `resolution_m`) say it is.
        expected: f64,
    },
    /// The sample is not of the topic's type (a bug in the caller).
    #[error("the sample is not of topic {0}'s type")]
    WrongType(Topic),
}

fn finite(field: &'static str, value: f64) -> Result<(), Refused> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(Refused::NotFinite { field, value })
    }
}

fn within(field: &'static str, value: f64, ok: bool, range: &'static str) -> Result<(), Refused> {
    if ok {
        Ok(())
    } else {
        Err(Refused::OutOfRange {
            field,
            value,
            range,
        })
    }
}

fn of<T: 'static>(topic: Topic, sample: &dyn Any) -> Result<&T, Refused> {
    sample.downcast_ref::<T>().ok_or(Refused::WrongType(topic))
}

/// Checks one decoded sample of `topic` (its sample type, as [`Topic::visit`] gives it).
pub fn check_sample(topic: Topic, sample: &dyn Any) -> Result<(), Refused> {
    match topic {
        Topic::Scan => {
            let s: &LaserScan = of(topic, sample)?;
            finite("angle_min", s.angle_min.into())?;
            finite("angle_increment", s.angle_increment.into())?;
            finite("range_min", s.range_min.into())?;
            finite("range_max", s.range_max.into())?;
            let (lo, hi) = (s.range_min, s.range_max);
            within("range_min", lo.into(), lo >= 0.0, "[0, range_max]")?;
            within("range_max", hi.into(), hi >= lo, "[range_min, inf)")?;
            // a beam is a distance or a no-return (inf; NaN is read as one too)
            match s.ranges.iter().find(|r| **r < 0.0) {
                Some(r) => within("ranges", (*r).into(), false, "[0, inf]"),
                None => Ok(()),
            }
        }
        Topic::GroundTruth | Topic::Odom | Topic::PoseEstimate => {
            let p: &Pose2D = of(topic, sample)?;
            finite("x", p.x)?;
            finite("y", p.y)?;
            finite("theta", p.theta)
        }
        Topic::People => {
            let p: &People = of(topic, sample)?;
            for person in p.shown() {
                finite("people.x", person.x.into())?;
                finite("people.y", person.y.into())?;
                finite("people.radius", person.radius.into())?;
                within(
                    "people.radius",
                    person.radius.into(),
                    person.radius >= 0.0,
                    "[0, inf)",
                )?;
            }
            Ok(())
        }
        Topic::Goal => {
            let g: &Goal = of(topic, sample)?;
            finite("x", g.x)?;
            finite("y", g.y)
        }
        Topic::WheelTicks => {
            let t: &WheelTicks = of(topic, sample)?;
            finite("dt_s", t.dt_s.into())?;
            within("dt_s", t.dt_s.into(), t.dt_s >= 0.0, "[0, inf)")
        }
        Topic::WheelCommand => {
            let c: &WheelCommand = of(topic, sample)?;
            finite("left_rad_s", c.left_rad_s.into())?;
            finite("right_rad_s", c.right_rad_s.into())
        }
        Topic::Action => {
            let a: &Action = of(topic, sample)?;
            within(
                "index",
                a.index.into(),
                (a.index as usize) < ACTIONS || a.index == Action::HOLD,
                "the action indexes",
            )?;
            finite("v", a.v.into())?;
            finite("omega", a.omega.into())
        }
        Topic::Episode => {
            let e: &EpisodeStatus = of(topic, sample)?;
            within(
                "state",
                e.state.into(),
                EpisodeState::try_from(e.state).is_ok(),
                "the episode states 0 to 3",
            )
        }
        Topic::Grid => {
            let g: &OccupancyGrid = of(topic, sample)?;
            let (w, h) = (g.width as usize, g.height as usize);
            within("width", w as f64, w <= GRID_W, "[0, 256]")?;
            within("height", h as f64, h <= GRID_H, "[0, 256]")?;
            within(
                "width * height",
                (w * h) as f64,
                w * h <= GRID_CELLS,
                "the grid's cells",
            )?;
            let res = f64::from(g.resolution_m);
            finite("resolution_m", res)?;
            within("resolution_m", res, res > 0.0, "(0, inf)")?;
            finite("origin_x", g.origin_x)?;
            finite("origin_y", g.origin_y)
        }
        Topic::TrajectoryOccupancy | Topic::EStop => {
            // every value means something to the policy (NaN: not known, blocked) or the drive
            // (any non-zero `engaged`: stop)
            Ok(())
        }
    }
}

/// The layout fields of a `foxglove.Grid` message (floe's fields next to Foxglove's).
#[derive(Deserialize)]
struct GridLayout {
    width: Option<f64>,
    resolution_m: Option<f64>,
    column_count: Option<f64>,
    row_stride: Option<f64>,
    cell_stride: Option<f64>,
    cell_size: Option<CellSize>,
}

#[derive(Deserialize)]
struct CellSize {
    x: Option<f64>,
    y: Option<f64>,
}

/// Checks that the Foxglove fields of a `foxglove.Grid` message (`column_count`,
/// `row_stride`, `cell_stride`, `cell_size`) say what floe's fields say: Foxglove draws the
/// grid from them, floe from its own. Fields that are absent are not checked; a message that
/// is not JSON is left to the decoder.
pub fn check_grid_message(json: &[u8]) -> Result<(), Refused> {
    let Ok(g) = serde_json::from_slice::<GridLayout>(json) else {
        return Ok(());
    };
    let width = g.width.unwrap_or(0.0);
    // the resolution travels as an f32
    let res = g.resolution_m.map(|r| f64::from(r as f32));
    let cell = g.cell_size.as_ref();
    for (field, value, expected) in [
        ("column_count", g.column_count, Some(width)),
        ("row_stride", g.row_stride, Some(width)),
        ("cell_stride", g.cell_stride, Some(1.0)),
        ("cell_size.x", cell.and_then(|c| c.x), res),
        ("cell_size.y", cell.and_then(|c| c.y), res),
    ] {
        if let (Some(value), Some(expected)) = (value, expected)
            && value != expected
        {
            return Err(Refused::GridLayout {
                field,
                value,
                expected,
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::message_json;

    #[test]
    fn a_recorded_grid_passes_and_a_bad_layout_is_refused() {
        std::thread::Builder::new()
            .stack_size(32 << 20)
            .spawn(|| {
                let mut g = OccupancyGrid::new_boxed();
                g.set_geometry(0.05, -6.4, -6.4);
                let mut v = message_json(Topic::Grid, &*g as &dyn Any).unwrap();
                let bytes = serde_json::to_vec(&v).unwrap();
                assert_eq!(check_grid_message(&bytes), Ok(()));
                assert_eq!(check_sample(Topic::Grid, &*g as &dyn Any), Ok(()));
                v["cell_stride"] = 1e18.into();
                let bytes = serde_json::to_vec(&v).unwrap();
                assert!(matches!(
                    check_grid_message(&bytes),
                    Err(Refused::GridLayout {
                        field: "cell_stride",
                        ..
                    })
                ));
                g.width = 4096;
                assert!(check_sample(Topic::Grid, &*g as &dyn Any).is_err());
            })
            .unwrap()
            .join()
            .unwrap();
    }

    #[test]
    fn samples_the_processes_would_refuse_are_refused() {
        let a = Action {
            index: 99,
            ..Action::default()
        };
        assert!(check_sample(Topic::Action, &a as &dyn Any).is_err());
        let e = EpisodeStatus {
            state: 7,
            ..EpisodeStatus::default()
        };
        assert!(check_sample(Topic::Episode, &e as &dyn Any).is_err());
        let s = LaserScan {
            range_min: 0.1,
            range_max: 10.0,
            ..LaserScan::default()
        };
        assert_eq!(check_sample(Topic::Scan, &s as &dyn Any), Ok(()));
        assert_eq!(
            check_sample(Topic::Scan, &Goal::default() as &dyn Any),
            Err(Refused::WrongType(Topic::Scan))
        );
    }
}
