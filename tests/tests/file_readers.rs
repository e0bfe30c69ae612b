//! The readers of floe's own files fed mutated real files (the built-in scenarios, the
//! shipped policies): they never panic, never allocate by a size the file claims (a counting
//! allocator holds the largest single allocation), and what they accept is within the
//! limits every process checks, so it runs.

use floe_policy::file::PolicyFile;
use proptest::prelude::*;
use sim::scenario::Scenario;
use sim::world::World;

#[global_allocator]
static ALLOC: floe_tests::LargestAlloc = floe_tests::LargestAlloc;

/// No reader may allocate more than this at once for a file of a few KiB.
const MAX_ONE_ALLOCATION: usize = 64 << 20;

/// Values that break naive readers, written where a number was.
const HOSTILE_NUMBERS: &[&str] = &[
    "1e300",
    "-1e300",
    "nan",
    "inf",
    "-inf",
    "0",
    "-0.0",
    "1e-30",
    "3e38",
    "-1",
    "18446744073709551616",
    "4294967296",
    "1e9",
    "0.0001",
    "\"x\"",
    "[]",
    "{}",
];

/// One edit of a text file.
#[derive(Debug, Clone)]
enum TextEdit {
    /// Replace the `n`-th number with a hostile value.
    Number(usize, usize),
    /// Flip one bit of a byte.
    Flip(usize, u8),
    /// Delete a range of bytes.
    Delete(usize, usize),
    /// Duplicate a line.
    DuplicateLine(usize),
    /// Insert a line.
    Insert(usize, String),
}

fn text_edit() -> impl Strategy<Value = TextEdit> {
    prop_oneof![
        4 => (any::<usize>(), 0..HOSTILE_NUMBERS.len()).prop_map(|(n, v)| TextEdit::Number(n, v)),
        2 => (any::<usize>(), 0u8..8).prop_map(|(i, b)| TextEdit::Flip(i, b)),
        1 => (any::<usize>(), 1usize..40).prop_map(|(i, n)| TextEdit::Delete(i, n)),
        1 => any::<usize>().prop_map(TextEdit::DuplicateLine),
        2 => (any::<usize>(), prop::sample::select(vec![
            "[[obstacle]]\ncenter = [1e30, 2.0]\nsize = [1.0, 1.0]",
            "[[person]]\nroute = [[1.0, 1.0]]\nspeed = 1.0\nstart_phase = 0.0",
            "[episode]\ndt = 0.001\nmax_sim_seconds = 86400.0",
            "[lidar]\nrange_min = 50.0",
            "[robot]\npayload_kg = 1e9",
            "tolerance = 0.0",
            "[[person]]\nroute = []\nspeed = 0.5",
        ])).prop_map(|(i, l)| TextEdit::Insert(i, l.to_string())),
    ]
}

fn apply_text(text: &str, edit: &TextEdit) -> String {
    let mut b = text.as_bytes().to_vec();
    match edit {
        TextEdit::Number(n, v) => {
            let numbers: Vec<(usize, usize)> = number_spans(text);
            if let Some(&(s, e)) = numbers.get(n % numbers.len().max(1)) {
                b.splice(s..e, HOSTILE_NUMBERS[*v].bytes());
            }
        }
        TextEdit::Flip(i, bit) => {
            let i = i % b.len();
            b[i] ^= 1 << bit;
        }
        TextEdit::Delete(i, n) => {
            let i = i % b.len();
            let e = (i + n).min(b.len());
            b.drain(i..e);
        }
        TextEdit::DuplicateLine(i) => {
            let lines: Vec<&str> = text.lines().collect();
            let k = i % lines.len();
            let mut out: Vec<&str> = lines.clone();
            out.insert(k, lines[k]);
            return out.join("\n");
        }
        TextEdit::Insert(i, line) => {
            let lines: Vec<&str> = text.lines().collect();
            let k = i % (lines.len() + 1);
            let mut out: Vec<&str> = lines;
            out.insert(k, line);
            return out.join("\n");
        }
    }
    String::from_utf8_lossy(&b).into_owned()
}

/// Byte ranges of the numbers in `text`.
fn number_spans(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts =
            b[i].is_ascii_digit() || (b[i] == b'-' && b.get(i + 1).is_some_and(u8::is_ascii_digit));
        if starts && (i == 0 || !b[i - 1].is_ascii_alphanumeric() && b[i - 1] != b'_') {
            let s = i;
            i += 1;
            while i < b.len() && (b[i].is_ascii_digit() || b".eE-+".contains(&b[i])) {
                i += 1;
            }
            out.push((s, i));
        } else {
            i += 1;
        }
    }
    out
}

/// What an accepted scenario must satisfy: the processes' limits, and it runs.
fn accepted_scenario_runs(s: &Scenario) {
    sim::limits::check_lidar(&s.lidar).expect("an accepted lidar passes the processes' check");
    sim::limits::check_robot(&s.robot).expect("an accepted robot passes the processes' check");
    assert!(
        s.max_ticks() <= sim::limits::MAX_EPISODE_TICKS,
        "{}",
        s.max_ticks()
    );
    assert!(s.start.distance_to(s.goal) > s.goal_tolerance);
    let mut world = World::new(s, 1);
    let mut scan = [0.0f32; sim::lidar::SCAN_BEAMS];
    for _ in 0..3 {
        world.scan(&mut scan);
        world.advance(sim::robot::WheelSpeeds {
            left: 1.0,
            right: 0.5,
        });
    }
    let _ = sim::path::shortest_path(s);
}

fn builtin_texts() -> Vec<&'static str> {
    sim::builtin::names()
        .into_iter()
        .filter_map(sim::builtin::toml)
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn mutated_scenarios_are_refused_or_run(
        which in any::<usize>(),
        edits in prop::collection::vec(text_edit(), 1..4),
    ) {
        let texts = builtin_texts();
        let mut text = texts[which % texts.len()].to_string();
        for e in &edits {
            text = apply_text(&text, e);
        }
        match Scenario::from_toml_str("mutated.toml", &text) {
            Ok(s) => accepted_scenario_runs(&s),
            Err(e) => {
                let line = e.to_string();
                prop_assert!(line.starts_with("mutated.toml"), "{line}");
                prop_assert!(!line.contains('\n'), "one line: {line}");
            }
        }
        prop_assert!(floe_tests::largest_allocation() < MAX_ONE_ALLOCATION);
    }
}

/// One edit of a binary file.
#[derive(Debug, Clone)]
enum ByteEdit {
    Flip(usize, u8),
    /// Overwrite 8 bytes with a huge little-endian number.
    Huge(usize, u64),
    Truncate(usize),
    Insert(usize, Vec<u8>),
}

fn byte_edit() -> impl Strategy<Value = ByteEdit> {
    prop_oneof![
        (any::<usize>(), 0u8..8).prop_map(|(i, b)| ByteEdit::Flip(i, b)),
        (
            any::<usize>(),
            prop::sample::select(vec![
                u64::MAX,
                u32::MAX as u64,
                1 << 40,
                0x7FF8_0000_0000_0000
            ])
        )
            .prop_map(|(i, v)| ByteEdit::Huge(i, v)),
        any::<usize>().prop_map(ByteEdit::Truncate),
        (any::<usize>(), prop::collection::vec(any::<u8>(), 1..64))
            .prop_map(|(i, v)| ByteEdit::Insert(i, v)),
    ]
}

fn apply_bytes(b: &mut Vec<u8>, edit: &ByteEdit, header_end: usize) {
    if b.is_empty() {
        return;
    }
    // half of the edits land in the preamble and header, where the parsing is
    let at = |i: usize| {
        if i.is_multiple_of(2) {
            i % header_end.min(b.len()).max(1)
        } else {
            i % b.len()
        }
    };
    match edit {
        ByteEdit::Flip(i, bit) => {
            let i = at(*i);
            b[i] ^= 1 << bit;
        }
        ByteEdit::Huge(i, v) => {
            let i = at(*i).min(b.len().saturating_sub(8));
            let n = (b.len() - i).min(8);
            b[i..i + n].copy_from_slice(&v.to_le_bytes()[..n]);
        }
        ByteEdit::Truncate(i) => b.truncate(i % b.len()),
        ByteEdit::Insert(i, v) => {
            let i = at(*i);
            b.splice(i..i, v.iter().copied());
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn mutated_policy_files_are_refused_or_decide_finitely(
        which in 0usize..2,
        edits in prop::collection::vec(byte_edit(), 1..4),
    ) {
        let path = format!("{}/../policies/{}.floepol", env!("CARGO_MANIFEST_DIR"), ["dqn", "ql"][which]);
        let original = std::fs::read(&path).unwrap();
        let header_end = 12 + u32::from_le_bytes(original[8..12].try_into().unwrap()) as usize;
        let mut b = original.clone();
        for e in &edits {
            apply_bytes(&mut b, e, header_end);
        }
        match PolicyFile::from_bytes(&b, "mutated.floepol") {
            Ok(f) => {
                // Only an edit that changed nothing (or nothing checked) loads; it decides.
                let policy = floe_policy::Policy::from(f.policy);
                let obs = [0.5f32; sim::observation::OBS_LEN];
                let zeros = [0.0f32; sim::robot::N_ACTIONS];
                let q = policy.scores(&obs, sim::geometry::Pose2::new(1.0, 1.0, 0.0), sim::geometry::Vec2::new(5.0, 5.0), (&zeros, &zeros));
                prop_assert!(q.iter().all(|v| v.is_finite()), "{q:?}");
            }
            Err(e) => {
                let line = e.to_string();
                prop_assert!(line.contains("mutated.floepol"), "{line}");
                prop_assert!(!line.contains('\n'), "one line: {line}");
            }
        }
        prop_assert!(floe_tests::largest_allocation() < MAX_ONE_ALLOCATION);
    }
}
