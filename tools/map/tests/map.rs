//! `floe map` against a small publisher in the test (a grid with a block, the robot at the
//! origin, its straight-ahead trajectory blocked, a goal), as a PNG and as text.

use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use floe_tests::{temp_dir, unique_ns};
use shared_types::{
    Action, FloeNode, Goal, Header, Namespace, OccupancyGrid, Pose2D, Topic, TrajectoryOccupancy,
    monotonic_ns,
};

const MAP: &str = env!("CARGO_BIN_EXE_floe-map");

fn map(args: &[&str]) -> Output {
    let mut child = Command::new(MAP)
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let end = Instant::now() + Duration::from_secs(60);
    while child.try_wait().unwrap().is_none() {
        if Instant::now() > end {
            let _ = child.kill();
            panic!("floe-map {args:?} hung");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    child.wait_with_output().unwrap()
}

/// Publishes a fixed scene in `ns` every 20 ms until dropped.
/// Runs until dropped.
struct Scene {
    _thread: floe_tests::Background,
}

impl Scene {
    fn start(ns: &str) -> Self {
        let ns = Namespace::new(ns).unwrap();
        let thread = floe_tests::Background::spawn(8 << 20, move |stop| {
            let node = FloeNode::builder("test-scene")
                .namespace(ns)
                .create()
                .unwrap();
            let grid = node.publisher::<OccupancyGrid>().unwrap();
            let pose = node.publisher_on::<Pose2D>(Topic::PoseEstimate).unwrap();
            let occ = node.publisher::<TrajectoryOccupancy>().unwrap();
            let goal = node.publisher::<Goal>().unwrap();
            let action = node.publisher::<Action>().unwrap();
            while !stop() {
                let h = Header::at(monotonic_ns());
                grid.publish_with(|g| {
                    g.header = h;
                    g.set_geometry(0.05, -6.4, -6.4);
                    for iy in 0..256 {
                        for ix in 0..256 {
                            let (x, y) = g.cell_center(ix, iy);
                            let v = if (1.0..1.5).contains(&x) && (0.0..0.5).contains(&y) {
                                60
                            } else if x.abs() < 3.0 && y.abs() < 3.0 {
                                -40
                            } else {
                                0
                            };
                            *g.cell_mut(ix, iy).unwrap() = v;
                        }
                    }
                })
                .unwrap();
                pose.publish(&Pose2D {
                    header: h,
                    ..Pose2D::default()
                })
                .unwrap();
                occ.publish(&TrajectoryOccupancy {
                    header: h,
                    priority: [0.1, 0.1, 1.0, 0.1, 0.0],
                    support: [0.2; 5],
                })
                .unwrap();
                goal.publish(&Goal {
                    header: h,
                    x: 3.0,
                    y: 2.0,
                })
                .unwrap();
                action
                    .publish(&Action {
                        header: h,
                        index: 4,
                        shield_mask: 1 << 2,
                        ..Action::default()
                    })
                    .unwrap();
                std::thread::sleep(Duration::from_millis(20));
            }
        });
        Self { _thread: thread }
    }
}

/// Pixel of world point (x, y) in the figure whose map begins at `at` (4 px a cell of
/// 0.05 m, 16 px margin, y up).
fn px(at: (u32, u32), x: f64, y: f64) -> (u32, u32) {
    let s = 80.0;
    (
        at.0 + (16.0 + (x + 6.4) * s) as u32,
        at.1 + (16.0 + (12.8 - (y + 6.4)) * s) as u32,
    )
}

#[test]
fn map_draws_grid_robot_trajectories_and_goal() {
    let ns = unique_ns("map");
    let _scene = Scene::start(&ns);
    let dir = temp_dir("map");
    let png = dir.path().join("map.png");
    let o = map(&["--ns", &ns, "-o", &png.display().to_string(), "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let info: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(info["action"], 4);
    let map_at = (
        info["map_at_px"][0].as_u64().unwrap() as u32,
        info["map_at_px"][1].as_u64().unwrap() as u32,
    );
    // the 1056 px map (12.8 m at 80 px/m and its margins) fits beside its axes and legend
    let (w, h) = (
        info["width_px"].as_u64().unwrap() as u32,
        info["height_px"].as_u64().unwrap() as u32,
    );
    assert!(map_at.0 + 1056 < w && map_at.1 + 1056 < h, "{info}");
    let legend: Vec<&str> = info["legend"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l.as_str().unwrap())
        .collect();
    for entry in [
        "unknown cell",
        "robot at the pose estimate",
        "trajectory, Priority 1 (blocked)",
        "chosen: action 4 (thicker line)",
        "masked by the safety shield (dashed)",
        "goal",
    ] {
        assert!(legend.contains(&entry), "{entry} not in {legend:?}");
    }

    let pic = tiny_skia::Pixmap::load_png(&png).unwrap();
    assert_eq!((pic.width(), pic.height()), (w, h));
    let at = |x: f64, y: f64| {
        let (u, v) = px(map_at, x, y);
        let c = pic.pixel(u, v).unwrap().demultiply();
        (c.red(), c.green(), c.blue())
    };
    let (r, g, b) = at(1.25, 0.25);
    assert!(r < 40 && g < 40 && b < 40, "occupied cell: {:?}", (r, g, b));
    assert_eq!(at(-5.0, -5.0), (190, 190, 190), "unknown cell");
    assert_eq!(at(-2.0, 2.0), (255, 255, 255), "free cell");
    let (r, g, _) = at(3.0, 2.0);
    assert!(r > 180 && g < 80, "goal: {:?}", at(3.0, 2.0));
    // the straight-ahead trajectory (Priority 1.0: red) ends 0.45 m ahead
    let (r, g, _) = at(0.43, 0.0);
    assert!(
        r > 150 && g < 100,
        "blocked trajectory: {:?}",
        at(0.43, 0.0)
    );

    let o = map(&["--ns", &ns, "--once", "--cols", "64"]);
    assert!(o.status.success());
    let t = String::from_utf8_lossy(&o.stdout);
    assert!(
        t.contains('#') && t.contains('.') && t.contains('>') && t.contains('G'),
        "{t}"
    );
    assert!(!t.contains('\x1b'), "no colours into a pipe");
    assert!(
        t.contains("action 2 (+0.00 rad/s): priority 1.00  support 0.20  (masked by the shield)"),
        "{t}"
    );
    assert!(
        t.contains("action 4 (+1.50 rad/s): priority 0.00  support 0.20  <- chosen"),
        "{t}"
    );
    assert!(t.contains("goal at (3.00, 2.00), 3.61 m away"), "{t}");
}

#[test]
fn no_grid_is_a_clear_error() {
    let ns = unique_ns("nogrid");
    let o = map(&["--ns", &ns, "--once", "--timeout", "0.3"]);
    assert_eq!(o.status.code(), Some(1));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("no grid on floe/") && e.lines().count() == 1,
        "{e}"
    );
    let o = map(&["--ns", "bad/ns", "--once"]);
    assert_eq!(o.status.code(), Some(1));
    let o = map(&["--cols", "3", "--once"]);
    assert_eq!(o.status.code(), Some(1));
}
