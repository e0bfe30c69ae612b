//! `floe-zenoh`: `floe bridge` and the tools across the network. `floe topic`, `floe
//! record`, `floe goal` and `floe estop` given `--zenoh` run `floe-zenoh topic|record|goal|
//! estop` with the same arguments. Everything lives in the library ([`floe_zenoh`]); this
//! parses the command line and wires it up.

use std::process::ExitCode;
use std::time::Duration;

use clap::{Args, Parser, Subcommand};
use floe_runtime::control::{EStopArgs, GoalArgs};
use floe_runtime::{NamespaceArg, Shutdown};
use floe_topic::cli::{Command as TopicCommand, StatOpts};
use floe_topic::echo::{EchoOptions, echo_tap};
use floe_topic::error::Ending;
use floe_topic::report::{StatKind, stat_tap};
use floe_zenoh::bridge::{self, BridgeOptions};
use floe_zenoh::rate::Rates;
use floe_zenoh::remote::{RemoteTaps, ZenohTap, list_bridges, send_command};
use floe_zenoh::session::{BridgeZenoh, ToolZenoh, error_text, open};
use shared_types::{Header, Namespace, ServicePath, Topic, TopicSample, monotonic_ns};

#[derive(Parser, Debug)]
#[command(
    name = "floe-zenoh",
    version,
    about = "floe across machines: the Zenoh bridge (floe bridge) and the tools through it (--zenoh)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Carry a namespace's topics to Zenoh and take checked commands back (floe bridge).
    Bridge(BridgeArgs),
    /// floe topic list / echo / hz / delay / bw through a robot's bridge.
    Topic(RemoteTopic),
    /// floe record through a robot's bridge.
    Record(RemoteRecord),
    /// floe goal through a robot's bridge (waits up to 5 s for it; --hold does not apply).
    Goal(RemoteGoal),
    /// floe estop through a robot's bridge (waits up to 5 s for it; --hold does not apply).
    Estop(RemoteEStop),
}

#[derive(Args, Debug)]
#[command(allow_negative_numbers = true)]
struct BridgeArgs {
    /// Topics to export (default: every topic).
    topics: Vec<String>,
    #[command(flatten)]
    ns: NamespaceArg,
    /// Mirror this remote namespace into --ns: its topics come in byte for byte, and the
    /// local goal and e-stop go out to it (run on the machine that watches the robot).
    #[arg(long, value_name = "NS")]
    mirror: Option<String>,
    /// Export rates for slow links, TOPIC=HZ,... (the grid is at 2 Hz unless given).
    #[arg(long, default_value = "", value_parser = rates)]
    rate: Rates,
    /// Take in no commands (goal, estop) from Zenoh: export only.
    #[arg(long)]
    no_import: bool,
    /// Highest rate of each imported command, Hz (0.01 to 100; an e-stop that changes the
    /// state always passes).
    #[arg(long, default_value = "5", value_parser = import_hz)]
    max_import_hz: f64,
    /// How often the taps are polled, milliseconds (0.1 to 100).
    #[arg(long, default_value = "1", value_parser = poll_ms)]
    poll_ms: f64,
    /// Stop after this many seconds (0.001 to 31536000).
    #[arg(long, value_parser = floe_runtime::seconds)]
    duration: Option<Duration>,
    /// Print a summary as one JSON object on stdout at exit.
    #[arg(long)]
    json: bool,
    /// Run at normal priority (by default the bridge only uses CPU time the stack leaves).
    #[arg(long)]
    no_idle: bool,
    #[command(flatten)]
    zenoh: BridgeZenoh,
}

fn rates(s: &str) -> Result<Rates, String> {
    s.parse()
}

fn import_hz(s: &str) -> Result<f64, String> {
    floe_runtime::number_in(s, 0.01, 100.0, "Hz")
}

fn poll_ms(s: &str) -> Result<f64, String> {
    floe_runtime::number_in(s, 0.1, 100.0, "ms")
}

#[derive(Args, Debug)]
struct RemoteTopic {
    /// Namespace of the robot (list: only this one; default: every bridge that answers).
    #[arg(long, global = true)]
    ns: Option<String>,
    /// Run at normal priority.
    #[arg(long, global = true)]
    no_idle: bool,
    #[command(flatten)]
    zenoh: ToolZenoh,
    #[command(subcommand)]
    command: TopicCommand,
}

#[derive(Args, Debug)]
struct RemoteRecord {
    #[command(flatten)]
    record: floe_bag::recorder::RecordArgs,
    #[command(flatten)]
    ns: NamespaceArg,
    #[command(flatten)]
    zenoh: ToolZenoh,
}

#[derive(Args, Debug)]
#[command(allow_negative_numbers = true)]
struct RemoteGoal {
    #[command(flatten)]
    goal: GoalArgs,
    #[command(flatten)]
    ns: NamespaceArg,
    #[command(flatten)]
    zenoh: ToolZenoh,
}

#[derive(Args, Debug)]
struct RemoteEStop {
    #[command(flatten)]
    estop: EStopArgs,
    #[command(flatten)]
    ns: NamespaceArg,
    #[command(flatten)]
    zenoh: ToolZenoh,
}

/// How long a tool waits for the robot's bridge to match its command.
const MATCH_WAIT: Duration = Duration::from_secs(5);

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Bridge(a) => floe_runtime::tool_main("floe bridge", |s| run_bridge(&a, s)),
        Command::Topic(a) => floe_runtime::tool_main("floe topic", |s| run_topic(a, s)),
        Command::Record(a) => floe_runtime::tool_main("floe record", |s| {
            let ns = a.ns.namespace()?;
            // the recorder switches to the idle class itself (before the session's threads
            // start would be better, but they are few and mostly wait)
            let session = open(a.zenoh.config()?)?;
            let mut source = RemoteTaps::new(&session, ns);
            let r = floe_bag::recorder::run(&a.record, &mut source, s);
            let _ = session.close();
            r.map_err(anyhow::Error::msg)?;
            Ok(ExitCode::SUCCESS)
        }),
        Command::Goal(a) => floe_runtime::tool_main("floe goal", |s| {
            let goal = a.goal.sample(Header::at(monotonic_ns()));
            command(&a.ns, &a.zenoh, &goal, "floe goal", s)
        }),
        Command::Estop(a) => floe_runtime::tool_main("floe estop", |s| {
            let stop = a.estop.sample(Header::at(monotonic_ns()));
            command(&a.ns, &a.zenoh, &stop, "floe estop", s)
        }),
    }
}

/// Whether an endpoint is reachable from other machines.
fn beyond_loopback(endpoint: &str) -> bool {
    let host = endpoint
        .split_once('/')
        .map_or(endpoint, |(_, rest)| rest)
        .rsplit_once(':')
        .map_or(endpoint, |(host, _)| host);
    !(host.starts_with("127.") || host == "localhost" || host == "[::1]")
}

fn run_bridge(a: &BridgeArgs, shutdown: &Shutdown) -> anyhow::Result<ExitCode> {
    let ns = a.ns.namespace()?;
    let mirror = a.mirror.as_deref().map(Namespace::new).transpose()?;
    let topics = a
        .topics
        .iter()
        .map(|t| t.parse::<Topic>())
        .collect::<Result<Vec<_>, _>>()?;
    if mirror.is_some() && !topics.is_empty() {
        anyhow::bail!("a mirror takes in every topic and sends back the commands: name no topics");
    }
    let config = a.zenoh.config(mirror.is_none())?;
    let listen = a.zenoh.listen_endpoints(mirror.is_none());
    for l in listen
        .iter()
        .filter(|l| l.starts_with("tcp/") && beyond_loopback(l))
    {
        eprintln!(
            "floe bridge: warning: listening on {l} without TLS: anyone who can reach this machine can read namespace {ns}{} (TLS and passwords: --zenoh-config, see the README)",
            if a.no_import || mirror.is_some() {
                ""
            } else {
                " and send it goals and e-stops"
            }
        );
    }
    if !a.no_idle && !floe_topic::become_idle() {
        eprintln!("floe bridge: warning: cannot switch to the idle scheduling class");
    }
    // the session's threads are started here and inherit the scheduling class
    let session = open(config)?;
    let opts = BridgeOptions {
        ns,
        mirror,
        topics,
        rates: a.rate.clone(),
        import: !a.no_import && mirror.is_none(),
        max_import_hz: a.max_import_hz,
        poll: Duration::from_secs_f64(a.poll_ms * 1e-3),
        duration: a.duration,
        unix_at_monotonic_zero_ns: floe_bag::WallClock::now().offset_ns(),
    };
    let zid = session.zid();
    let report = bridge::run(&session, &opts, shutdown, &mut || match mirror {
        Some(m) => eprintln!(
            "floe bridge: mirroring namespace {m} into {ns} (Zenoh id {zid}); commands of {ns} go to {m}"
        ),
        None => eprintln!(
            "floe bridge: exporting namespace {ns} to floe/{ns}/* (listening on {}; Zenoh id {zid}){}",
            match (&a.zenoh.zenoh_config, listen.is_empty()) {
                (_, false) => listen.join(", "),
                (Some(file), true) => format!("the endpoints of {}", file.display()),
                (None, true) => "nothing".to_owned(),
            },
            if opts.import {
                "; goal and estop taken in"
            } else {
                ""
            }
        ),
    });
    let _ = session.close().wait_close();
    let report = report?;
    if a.json {
        floe_topic::out_line(&serde_json::to_string(&report).unwrap_or_default());
    } else {
        let sent: u64 = report.exported.values().map(|c| c.sent).sum();
        let imported: u64 = report.imported.values().sum();
        let refused: u64 = report.refused.values().sum();
        eprintln!(
            "floe bridge: sent {sent} samples in {:.1} s; {imported} taken in, {refused} refused",
            report.seconds
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// `Session::close` as a blocking call.
trait WaitClose {
    fn wait_close(self) -> zenoh::Result<()>;
}

impl<T: zenoh::Wait<To = zenoh::Result<()>>> WaitClose for T {
    fn wait_close(self) -> zenoh::Result<()> {
        self.wait()
    }
}

fn run_topic(a: RemoteTopic, shutdown: &Shutdown) -> anyhow::Result<ExitCode> {
    if !a.no_idle && !floe_topic::become_idle() {
        eprintln!("floe topic: warning: cannot switch to the idle scheduling class");
    }
    let ns_filter = a.ns.as_deref().map(Namespace::new).transpose()?;
    let ns = Namespace::from_arg_or_env(a.ns.as_deref())?;
    // what cannot work through Zenoh is refused before connecting
    match &a.command {
        TopicCommand::List { rate: true, .. } => anyhow::bail!(
            "--rate is not measured through Zenoh: use floe topic hz --zenoh ... TOPIC"
        ),
        TopicCommand::Info { .. } => anyhow::bail!(
            "floe topic info needs the robot's shared memory: through Zenoh, floe topic list --zenoh shows each topic's type, size and ports"
        ),
        TopicCommand::Echo { tap, .. } => {
            floe_topic::follow::check_tap_opts(tap)?;
        }
        TopicCommand::Hz(o) | TopicCommand::Delay(o) | TopicCommand::Bw(o) => {
            floe_topic::report::check_stat_opts(o)?;
            floe_topic::follow::check_tap_opts(&o.tap)?;
        }
        TopicCommand::List { .. } => {}
    }
    let session = open(a.zenoh.config()?)?;
    // one topic: a namespace no bridge exports is an error, as a topic nobody has is here
    let tap_opts = match &a.command {
        TopicCommand::Echo { tap, .. } => Some(tap),
        TopicCommand::Hz(o) | TopicCommand::Delay(o) | TopicCommand::Bw(o) => Some(&o.tap),
        _ => None,
    };
    if let Some(t) = tap_opts
        && !t.wait
        && floe_zenoh::remote::find_bridge(&session, &ns, Duration::from_secs(2))
            .ok()
            .flatten()
            .is_none()
    {
        anyhow::bail!(
            "no bridge of namespace {ns} answered through {} (is `floe bridge --ns {ns}` running there? pass --wait to wait for it)",
            a.zenoh.zenoh.join(", ")
        );
    }
    if matches!(a.command, TopicCommand::Delay(_)) {
        eprintln!(
            "floe topic: note: through Zenoh, delay compares the robot's stamps with this machine's clock"
        );
    }
    let ending = match a.command {
        TopicCommand::List { json, .. } => {
            list(&session, ns_filter, json, &a.zenoh.zenoh)?;
            Ending::Finished
        }
        TopicCommand::Info { .. } => Ending::Finished,
        TopicCommand::Echo {
            tap,
            count,
            json,
            field,
            raw,
        } => {
            let topic = floe_topic::follow::check_tap_opts(&tap)?;
            let remote = ZenohTap::open(&session, ServicePath { ns, topic }, raw)
                .map_err(|e| anyhow::anyhow!("cannot subscribe: {}", error_text(&e)))?;
            let o = EchoOptions {
                count,
                json,
                field,
                raw,
            };
            echo_tap(Box::new(remote), &tap, &o, shutdown)?
        }
        TopicCommand::Hz(o) => stat(&session, ns, &o, StatKind::Hz, shutdown)?,
        TopicCommand::Delay(o) => stat(&session, ns, &o, StatKind::Delay, shutdown)?,
        TopicCommand::Bw(o) => stat(&session, ns, &o, StatKind::Bw, shutdown)?,
    };
    let _ = session.close().wait_close();
    Ok(match ending {
        Ending::Finished => ExitCode::SUCCESS,
        Ending::Interrupted => ExitCode::from(130),
    })
}

fn stat(
    session: &zenoh::Session,
    ns: Namespace,
    o: &StatOpts,
    kind: StatKind,
    shutdown: &Shutdown,
) -> anyhow::Result<Ending> {
    let topic = floe_topic::follow::check_tap_opts(&o.tap)?;
    let remote = ZenohTap::open(session, ServicePath { ns, topic }, false)
        .map_err(|e| anyhow::anyhow!("cannot subscribe: {}", error_text(&e)))?;
    Ok(stat_tap(Box::new(remote), o, kind, shutdown)?)
}

fn list(
    session: &zenoh::Session,
    ns: Option<Namespace>,
    json: bool,
    endpoints: &[String],
) -> anyhow::Result<()> {
    let mut bridges = list_bridges(session, Duration::from_secs(2))
        .map_err(|e| anyhow::anyhow!("cannot ask the bridges: {}", error_text(&e)))?;
    if let Some(ns) = ns {
        bridges.retain(|b| b.namespace == ns.as_str());
    }
    if bridges.is_empty() {
        anyhow::bail!(
            "no floe bridge{} answered through {} (is `floe bridge` running there?)",
            ns.map(|n| format!(" of namespace {n}")).unwrap_or_default(),
            endpoints.join(", ")
        );
    }
    if json {
        floe_topic::out_line(&serde_json::to_string(&bridges)?);
        return Ok(());
    }
    let rows: Vec<Vec<String>> = bridges
        .iter()
        .flat_map(|b| {
            b.topics.iter().map(move |t| {
                vec![
                    b.namespace.clone(),
                    b.host.clone(),
                    t.topic.clone(),
                    if t.type_name.is_empty() {
                        "(not yet)".into()
                    } else {
                        t.type_name.clone()
                    },
                    t.size.to_string(),
                    t.publishers.to_string(),
                    t.subscribers.to_string(),
                    t.rate_hz.map_or("-".into(), |r| format!("{r} Hz")),
                    t.sent.to_string(),
                ]
            })
        })
        .collect();
    floe_topic::out(&floe_topic::list::table(
        &[
            "NAMESPACE",
            "HOST",
            "TOPIC",
            "TYPE",
            "SIZE",
            "PUBS",
            "SUBS",
            "RATE",
            "SENT",
        ],
        &rows,
    ));
    Ok(())
}

fn command<T: TopicSample>(
    ns: &NamespaceArg,
    zenoh: &ToolZenoh,
    sample: &T,
    tool: &str,
    stop: &Shutdown,
) -> anyhow::Result<ExitCode> {
    let ns = ns.namespace()?;
    let session = open(zenoh.config()?)?;
    let matched = send_command(&session, &ns, sample, MATCH_WAIT, stop)
        .map_err(|e| anyhow::anyhow!("cannot send through Zenoh: {}", error_text(&e)))?;
    let _ = session.close().wait_close();
    if matched {
        Ok(ExitCode::SUCCESS)
    } else {
        let topic = T::TOPIC.map_or("?", |t| t.name());
        eprintln!(
            "{tool}: warning: no bridge of namespace {ns} took in {topic} through {} within {} s",
            zenoh.zenoh.join(", "),
            MATCH_WAIT.as_secs_f64()
        );
        Ok(ExitCode::from(3))
    }
}
