//! [`run`]: `floe map` itself. It taps the stack, waits for the first [`Snapshot`], then
//! writes a PNG (`-o`, with [`drawn_json`] on stdout under `--json`) or shows the live text
//! view.
//!
//! ```
//! use floe_map::{Snapshot, figure};
//! use floe_map::run::drawn_json;
//! use shared_types::OccupancyGrid;
//! let mut snap = Snapshot::new(OccupancyGrid::new_boxed());
//! snap.grid.set_geometry(0.05, -6.4, -6.4);
//! let fig = figure(&snap, "floe map").unwrap();
//! let v = drawn_json("map.png".as_ref(), &fig, &snap);
//! assert_eq!((v["file"].as_str(), v["pose"].is_null()), (Some("map.png"), true));
//! assert_eq!(v["legend"][0], "unknown cell");
//! ```

use std::io::IsTerminal;
use std::path::Path;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use floe_runtime::Shutdown;
use serde_json::{Value, json};
use shared_types::Namespace;

use crate::cli::Args;
use crate::error::MapError;
use crate::feed::Feed;
use crate::{Snapshot, figure, text};

/// What `floe map -o FILE --json` prints: the file, the figure's size, where the map begins
/// in it (`map_at_px`, the grid's corner minus the 16 px margin), its legend, and what it
/// shows.
pub fn drawn_json(file: &Path, fig: &viz::Rendered, snap: &Snapshot) -> Value {
    json!({
        "file": file.display().to_string(),
        "width_px": fig.width,
        "height_px": fig.height,
        "map_at_px": fig.picture_at.map(|(x, y)| [x, y]),
        "legend": fig.legend,
        "grid": {"width": snap.grid.width, "height": snap.grid.height,
            "resolution_m": snap.grid.resolution_m,
            "origin_x": snap.grid.origin_x, "origin_y": snap.grid.origin_y},
        "pose": snap.pose.map(|p| json!({"x": p.x, "y": p.y, "theta": p.theta})),
        "goal": snap.goal.map(|g| json!({"x": g.x, "y": g.y})),
        "priority": snap.occupancy.map(|o| o.priority.to_vec()),
        "support": snap.occupancy.map(|o| o.support.to_vec()),
        "action": snap.action.map(|a| a.index),
    })
}

/// Runs `floe map` with `args` until done or Ctrl-C (exit code 130 while still waiting).
pub fn run(args: &Args, shutdown: &Shutdown) -> Result<ExitCode, MapError> {
    let ns = Namespace::from_arg_or_env(args.ns.as_deref())?;
    args.check()?;
    if !args.no_idle && !floe_topic::become_idle() {
        eprintln!("floe map: warning: cannot switch to the idle scheduling class");
    }
    let node = floe_topic::tap::tap_node("floe-map", ns)?;
    let pose_topic = args.pose.topic();
    let mut feed = Feed::open(&node, ns, pose_topic)?;
    let Some(mut snap) = feed.wait(ns, args.timeout, shutdown)? else {
        return Ok(ExitCode::from(130));
    };
    if snap.pose.is_none() {
        eprintln!(
            "floe map: warning: no pose on floe/{ns}/{} within {} s: drawing the grid alone",
            pose_topic, args.timeout
        );
    }
    if let Some(path) = &args.output {
        write_png(&snap, ns, path, args.json)?;
        return Ok(ExitCode::SUCCESS);
    }
    let color = args
        .color
        .unwrap_or_else(|| std::io::stdout().is_terminal());
    let live = !args.once;
    loop {
        let frame = text(&snap, args.cols, color);
        let ok = if live {
            let header = format!("floe map: namespace {ns} (Ctrl-C to stop)\n");
            floe_topic::out(&format!("\x1b[H\x1b[2J{header}{frame}"))
        } else {
            floe_topic::out(&frame)
        };
        if !ok || !live {
            return Ok(ExitCode::SUCCESS);
        }
        let next = Instant::now() + Duration::from_secs_f64(args.interval);
        while Instant::now() < next {
            if shutdown.requested() {
                return Ok(ExitCode::SUCCESS);
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        feed.refresh(&mut snap)?;
    }
}

/// Draws `snap` into a PNG at `path`; says so on stderr, or as JSON on stdout with `json`.
fn write_png(snap: &Snapshot, ns: Namespace, path: &Path, json: bool) -> Result<(), MapError> {
    let fig = figure(snap, &format!("floe map: SLAM-lite's grid, namespace {ns}"))?;
    fig.save(path)?;
    if json {
        floe_topic::out_line(&drawn_json(path, &fig, snap).to_string());
    } else {
        eprintln!(
            "floe map: wrote {} ({} x {} px)",
            path.display(),
            fig.width,
            fig.height
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::{Action, OccupancyGrid, Pose2D, TrajectoryOccupancy};

    #[test]
    fn drawn_json_reports_everything_drawn() {
        let mut snap = Snapshot::new(OccupancyGrid::new_boxed());
        snap.pose = Some(Pose2D {
            x: 1.0,
            ..Pose2D::default()
        });
        snap.occupancy = Some(TrajectoryOccupancy::default());
        snap.action = Some(Action {
            index: 2,
            ..Action::default()
        });
        let fig = viz::Rendered {
            png: Vec::new(),
            width: 10,
            height: 20,
            legend: vec!["goal".into()],
            picture_at: Some((3, 4)),
        };
        let v = drawn_json(Path::new("a.png"), &fig, &snap);
        assert_eq!(
            (v["width_px"].as_u64(), v["height_px"].as_u64()),
            (Some(10), Some(20))
        );
        assert_eq!(v["map_at_px"], serde_json::json!([3, 4]));
        assert_eq!(v["legend"][0], "goal");
        assert_eq!(v["pose"]["x"], 1.0);
        assert_eq!(v["action"], 2);
        assert!(v["goal"].is_null());
        assert_eq!(
            v["priority"].as_array().map(Vec::len),
            Some(shared_types::ACTIONS)
        );
    }
}
