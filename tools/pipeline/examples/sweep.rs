//! Success rate of a policy over seeds and scenarios, in-process (a quick look; `floe eval` is the real tool).
//! Run: cargo run --release -p floe-pipeline --example sweep -- dwa 20 paper-case1 paper-case2

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let policy = args.first().map_or("dwa", String::as_str);
    let n: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(10);
    for name in &args[2.min(args.len())..] {
        let s = sim::scenario::Scenario::load(name).expect("scenario");
        let stack = floe_pipeline::InProcessStack::new(
            s,
            floe_policy::load_policy(policy).expect("policy"),
            Default::default(),
        )
        .unwrap();
        let (mut goals, mut len) = (0, 0.0);
        let mut fails = Vec::new();
        for seed in 0..n {
            let r = stack.run_episode(1000 + seed, 0);
            if r.summary.outcome.as_str() == "goal" {
                goals += 1;
                len += r.summary.path_length_m;
            } else {
                fails.push((seed, r.summary.outcome.as_str()));
            }
        }
        println!(
            "{name}: {goals}/{n} goal, mean path {:.2} m, fails {fails:?}",
            len / goals.max(1) as f64
        );
    }
}
