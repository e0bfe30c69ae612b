//! Property tests: random and mutated byte streams into both parsers and the emulated
//! controller. No panic; every valid line that no mutation touched is still found.

use proptest::prelude::*;

use super::command_parser::CommandParser;
use super::device::{EmulatedController, EmulatedParams};
use super::lines::LineReader;
use super::protocol::{Command, PidGains, Reply, parse_reply};

fn reply() -> BoxedStrategy<Reply> {
    prop_oneof![
        Just(Reply::Ok),
        (any::<i64>(), any::<i64>()).prop_map(|(left, right)| Reply::Encoders { left, right }),
        (-5000i64..5000, -5000i64..5000).prop_map(|(left, right)| Reply::Encoders { left, right }),
    ]
    .boxed()
}

fn command() -> BoxedStrategy<Command> {
    prop_oneof![
        Just(Command::ReadEncoders),
        Just(Command::ResetEncoders),
        (any::<i32>(), any::<i32>()).prop_map(|(left, right)| Command::MotorSpeeds { left, right }),
        (-300i32..300, -300i32..300).prop_map(|(left, right)| Command::RawPwm { left, right }),
        (0i32..10_000, 0i32..10_000, 0i32..10_000, 1i32..10_000)
            .prop_map(|(kp, kd, ki, ko)| Command::UpdatePid(PidGains { kp, kd, ki, ko })),
    ]
    .boxed()
}

/// One edit of a line: replace, insert or delete a byte at a position (modulo length).
#[derive(Clone, Debug)]
enum Mutation {
    Replace(usize, u8),
    Insert(usize, u8),
    Delete(usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Mutation::Replace(i, b)),
        (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Mutation::Insert(i, b)),
        any::<usize>().prop_map(Mutation::Delete),
    ]
}

fn mutate(line: &mut Vec<u8>, mutations: &[Mutation]) {
    for m in mutations {
        match *m {
            Mutation::Replace(i, b) if !line.is_empty() => {
                let i = i % line.len();
                line[i] = b;
            }
            Mutation::Insert(i, b) => {
                let i = i % (line.len() + 1);
                line.insert(i, b);
            }
            Mutation::Delete(i) if !line.is_empty() => {
                let i = i % line.len();
                line.remove(i);
            }
            _ => {}
        }
    }
}

/// A stream item: a valid line, a mutated one, or garbage; each ends in the terminator.
#[derive(Clone, Debug)]
enum Item<T> {
    Valid(T),
    Mutated(T, Vec<Mutation>),
    Garbage(Vec<u8>),
}

fn items<T: Clone + std::fmt::Debug + 'static>(
    valid: BoxedStrategy<T>,
) -> impl Strategy<Value = Vec<Item<T>>> {
    prop::collection::vec(
        prop_oneof![
            3 => valid.clone().prop_map(Item::Valid),
            1 => (valid, prop::collection::vec(mutation(), 1..4))
                .prop_map(|(v, m)| Item::Mutated(v, m)),
            1 => prop::collection::vec(any::<u8>(), 0..120).prop_map(Item::Garbage),
        ],
        0..40,
    )
}

/// Builds the stream; returns it and the valid items in order.
fn build<T: Clone>(
    items: &[Item<T>],
    encode: impl Fn(&T) -> Vec<u8>,
    terminator: u8,
) -> (Vec<u8>, Vec<T>) {
    let mut stream = Vec::new();
    let mut expected = Vec::new();
    for item in items {
        match item {
            Item::Valid(v) => {
                stream.extend(encode(v));
                expected.push(v.clone());
            }
            Item::Mutated(v, mutations) => {
                let mut line = encode(v);
                line.pop();
                mutate(&mut line, mutations);
                stream.extend(line);
                stream.push(terminator);
            }
            Item::Garbage(bytes) => {
                stream.extend(bytes);
                stream.push(terminator);
            }
        }
    }
    (stream, expected)
}

/// Whether `expected` is a subsequence of `found` (greedy matching decides it).
fn is_subsequence<T: PartialEq>(expected: &[T], found: &[T]) -> bool {
    let mut found = found.iter();
    expected.iter().all(|e| found.any(|f| f == e))
}

fn replies_in(stream: &[u8], chunk: usize) -> Vec<Reply> {
    let mut reader = LineReader::<48>::new();
    let mut out = Vec::new();
    for part in stream.chunks(chunk.max(1)) {
        for &b in part {
            if let Some(Ok(line)) = reader.push(b)
                && let Ok(reply) = parse_reply(line)
            {
                out.push(reply);
            }
        }
    }
    out
}

fn commands_in(stream: &[u8]) -> Vec<Command> {
    let mut parser = CommandParser::new();
    stream
        .iter()
        .filter_map(|&b| parser.push(b))
        .filter_map(Result::ok)
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn random_bytes_never_panic_either_parser(bytes in prop::collection::vec(any::<u8>(), 0..600)) {
        let _ = parse_reply(&bytes);
        let _ = replies_in(&bytes, 7);
        let _ = commands_in(&bytes);
    }

    #[test]
    fn every_untouched_reply_line_is_found(items in items(reply()), chunk in 1usize..64) {
        let (stream, expected) = build(&items, |r| r.encode().as_bytes().to_vec(), b'\n');
        let found = replies_in(&stream, chunk);
        prop_assert!(is_subsequence(&expected, &found), "expected {expected:?}, found {found:?}");
    }

    #[test]
    fn every_untouched_command_line_is_found(items in items(command())) {
        let (stream, expected) = build(&items, |c| c.encode().as_bytes().to_vec(), b'\r');
        let found = commands_in(&stream);
        prop_assert!(is_subsequence(&expected, &found), "expected {expected:?}, found {found:?}");
    }

    #[test]
    fn the_device_answers_every_line_once_and_never_panics(
        bytes in prop::collection::vec(any::<u8>(), 0..600),
        counts in (any::<i64>(), any::<i64>()),
        frames in prop::collection::vec(-1e3f64..1e3, 0..20),
    ) {
        let mut device = EmulatedController::new(EmulatedParams::default());
        device.set_encoder_counts(counts.0, counts.1);
        let mut reply = Vec::new();
        device.feed(&bytes, 0.0, &mut reply).unwrap();
        let lines = reply.iter().filter(|&&b| b == b'\n').count();
        let commands = bytes.iter().filter(|&&b| b == b'\r').count();
        prop_assert_eq!(lines, commands);
        for now in frames {
            let pwm = device.pid_frame(now);
            prop_assert!(pwm.left.abs() <= 255 && pwm.right.abs() <= 255);
        }
    }

    #[test]
    fn valid_commands_round_trip(command in command()) {
        prop_assert_eq!(commands_in(command.encode().as_bytes()), vec![command]);
    }
}
