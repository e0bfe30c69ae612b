//! `floe-view` (run as `floe view`): a live Foxglove view of a running stack. The view lives
//! in the library ([`floe_view::run`]); this parses the command line.

use std::net::SocketAddr;
use std::process::ExitCode;
use std::time::Duration;

use clap::Parser;
use floe_bag::convert::SceneGeometry;
use floe_view::{ViewOptions, run};
use shared_types::Topic;

#[derive(Parser, Debug)]
#[command(
    name = "floe view",
    version,
    about = "Serve a running stack's topics live to Foxglove (WebSocket), and take goals from it",
    long_about = "Serve a running stack's topics live to Foxglove (WebSocket), and take goals from it.\n\n\
        In Foxglove: Open connection -> Foxglove WebSocket -> the URL printed at start \
        (ws://localhost:8765 by default). From a laptop, forward the port over ssh: \
        ssh -L 8765:localhost:8765 robot, then open ws://localhost:8765.",
    allow_negative_numbers = true
)]
struct Args {
    /// Topics to serve (default: every topic).
    topics: Vec<String>,
    #[command(flatten)]
    ns: floe_runtime::NamespaceArg,
    /// Address to listen on. Anything but loopback lets anyone on the network watch.
    #[arg(long, default_value = "127.0.0.1:8765")]
    bind: SocketAddr,
    /// Highest rate of the 64 KiB grid, Hz (0.1 to 50).
    #[arg(long, default_value = "2", value_parser = grid_hz)]
    grid_hz: f64,
    /// Accept goals published by clients (checked: finite, inside the map, rate-limited).
    #[arg(long)]
    allow_publish: bool,
    /// Highest rate of goals from clients, Hz (0.01 to 10).
    #[arg(long, default_value = "2", value_parser = goal_hz)]
    max_goal_hz: f64,
    /// The scenario whose robot and goal tolerance the scene draws (a built-in name,
    /// random:SEED or a TOML file; default: the paper's robot, 0.35 m).
    #[arg(long)]
    scenario: Option<String>,
    /// Stop after this many seconds (0.001 to 31536000).
    #[arg(long, value_parser = floe_runtime::seconds)]
    duration: Option<Duration>,
    /// Print a summary as one JSON object on stdout at exit.
    #[arg(long)]
    json: bool,
    /// Run at normal priority (by default the view only uses CPU time the stack leaves).
    #[arg(long)]
    no_idle: bool,
    /// How often the taps are polled, milliseconds (1 to 100; every topic buffers a few
    /// samples, so nothing is lost at the stack's rates).
    #[arg(long, default_value = "5", value_parser = poll_ms)]
    poll_ms: f64,
}

fn poll_ms(s: &str) -> Result<f64, String> {
    floe_runtime::number_in(s, 1.0, 100.0, "ms")
}

fn grid_hz(s: &str) -> Result<f64, String> {
    floe_runtime::number_in(s, 0.1, 50.0, "Hz")
}

fn goal_hz(s: &str) -> Result<f64, String> {
    floe_runtime::number_in(s, 0.01, 10.0, "Hz")
}

fn main() -> ExitCode {
    let args = Args::parse();
    floe_runtime::tool_main("floe view", |shutdown| {
        let ns = args.ns.namespace()?;
        let topics = args
            .topics
            .iter()
            .map(|t| t.parse::<Topic>())
            .collect::<Result<Vec<_>, _>>()?;
        let geometry = match &args.scenario {
            Some(name) => SceneGeometry::of(&sim::scenario::Scenario::load(name)?),
            None => SceneGeometry::default(),
        };
        let host = args.bind.ip().to_string();
        if floe_view::view::binds_beyond_loopback(&host) {
            eprintln!(
                "floe view: warning: listening on {}: anyone who can reach this machine can watch the robot{}",
                args.bind,
                if args.allow_publish {
                    " and send it goals"
                } else {
                    ""
                }
            );
        }
        if !args.no_idle && !floe_topic::become_idle() {
            eprintln!("floe view: warning: cannot switch to the idle scheduling class");
        }
        let opts = ViewOptions {
            ns,
            host,
            port: args.bind.port(),
            topics,
            grid_hz: args.grid_hz,
            allow_publish: args.allow_publish,
            max_goal_hz: args.max_goal_hz,
            geometry,
            poll: Duration::from_secs_f64(args.poll_ms * 1e-3),
            duration: args.duration,
        };
        let report = run(&opts, shutdown, &mut |url| {
            eprintln!(
                "floe view: serving namespace {ns} at {url} (Foxglove: Open connection -> Foxglove WebSocket -> {url}){}",
                if opts.allow_publish {
                    "; goals from clients accepted"
                } else {
                    ""
                }
            );
        })?;
        if args.json {
            floe_topic::out_line(&serde_json::to_string(&report).unwrap_or_default());
        } else {
            let sent: u64 = report.channels.values().map(|c| c.sent).sum();
            eprintln!(
                "floe view: sent {sent} messages in {:.1} s; {} goals published, {} refused",
                report.seconds,
                report.goals_published,
                report.goals_refused.values().sum::<u64>()
            );
        }
        Ok(ExitCode::SUCCESS)
    })
}
