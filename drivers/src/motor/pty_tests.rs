//! `Controller` against `EmulatedController` over a real pseudo-terminal pair, the
//! emulated side served by a thread.

use std::io::{ErrorKind, Read};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use serialport::{SerialPort, TTYPort};

use super::controller::{Controller, EncoderCounts, MotorError};
use super::device::{EmulatedController, EmulatedParams, Pwm};
use super::protocol::ReplyError;

/// The emulated controller on its own thread, serving the device end of a pty pair.
/// Emulated time (`now_s`) is set by the test.
struct Served {
    device: Arc<Mutex<EmulatedController>>,
    now_s: Arc<Mutex<f64>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Served {
    fn device(&self) -> MutexGuard<'_, EmulatedController> {
        self.device.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn set_now(&self, now_s: f64) {
        *self.now_s.lock().unwrap_or_else(|e| e.into_inner()) = now_s;
    }
}

impl Drop for Served {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

fn serve(mut port: TTYPort) -> Served {
    port.set_timeout(Duration::from_millis(5)).unwrap();
    let device = Arc::new(Mutex::new(EmulatedController::new(
        EmulatedParams::default(),
    )));
    let now_s = Arc::new(Mutex::new(0.0));
    let stop = Arc::new(AtomicBool::new(false));
    let thread = {
        let (device, now_s, stop) = (device.clone(), now_s.clone(), stop.clone());
        std::thread::spawn(move || {
            let mut buf = [0u8; 256];
            while !stop.load(Ordering::Relaxed) {
                match port.read(&mut buf) {
                    Ok(n) => {
                        let now = *now_s.lock().unwrap_or_else(|e| e.into_inner());
                        let mut device = device.lock().unwrap_or_else(|e| e.into_inner());
                        if device.feed(&buf[..n], now, &mut port).is_err() {
                            return;
                        }
                    }
                    Err(e) if e.kind() == ErrorKind::TimedOut => {}
                    Err(_) => return,
                }
            }
        })
    };
    Served {
        device,
        now_s,
        stop,
        thread: Some(thread),
    }
}

const REPLY_TIMEOUT: Duration = Duration::from_millis(200);

fn setup() -> (Controller<TTYPort>, Served) {
    let (mut host, device) = TTYPort::pair().unwrap();
    host.set_timeout(Duration::from_millis(5)).unwrap();
    (Controller::new(host, REPLY_TIMEOUT), serve(device))
}

#[test]
fn encoders_are_read() {
    let (mut controller, served) = setup();
    served.device().set_encoder_counts(123_456, -789);
    assert_eq!(
        controller.read_encoders().unwrap(),
        EncoderCounts {
            left: 123_456,
            right: -789
        }
    );
    // Many in a row: no reply is taken for the next command's.
    let start = Instant::now();
    for i in 0..50 {
        served.device().set_encoder_counts(i, -i);
        assert_eq!(
            controller.read_encoders().unwrap(),
            EncoderCounts { left: i, right: -i }
        );
    }
    eprintln!("e round trip over a pty: {:?} each", start.elapsed() / 50);
    assert_eq!(controller.stats().ok, 51);
}

#[test]
fn stale_lines_from_the_device_are_not_taken_for_the_reply() {
    let (mut host, device_port) = TTYPort::pair().unwrap();
    host.set_timeout(Duration::from_millis(5)).unwrap();
    let mut device_side = device_port.try_clone_native().unwrap();
    let served = serve(device_port);
    served.device().set_encoder_counts(7, 8);
    // A late reply (and a late OK) sitting in the host's input when it sends `e`.
    std::io::Write::write_all(&mut device_side, b"99 99\r\nOK\r\n").unwrap();
    let deadline = Instant::now() + Duration::from_secs(2);
    while host.bytes_to_read().unwrap() < 11 {
        assert!(Instant::now() < deadline, "stale bytes never arrived");
        std::thread::yield_now();
    }
    let mut controller = Controller::new(host, REPLY_TIMEOUT);
    assert_eq!(
        controller.read_encoders().unwrap(),
        EncoderCounts { left: 7, right: 8 }
    );
}

#[test]
fn m_is_answered_and_sets_the_targets() {
    let (mut controller, served) = setup();
    controller.set_ticks_per_frame(5, -3).unwrap();
    assert_eq!(served.device().targets(), (5, -3));
    assert!(served.device().is_moving());
    controller.stop().unwrap();
    assert!(!served.device().is_moving());
    controller.raw_pwm(300, -40).unwrap();
    assert_eq!(
        served.device().pid_frame(0.0),
        Pwm {
            left: 255,
            right: -40
        }
    );
}

#[test]
fn r_resets_the_encoders() {
    let (mut controller, served) = setup();
    served.device().set_encoder_counts(100, 200);
    controller.reset_encoders().unwrap();
    assert_eq!(
        controller.read_encoders().unwrap(),
        EncoderCounts::default()
    );
    served.device().set_encoder_counts(110, 190);
    assert_eq!(
        controller.read_encoders().unwrap(),
        EncoderCounts {
            left: 10,
            right: -10
        }
    );
}

#[test]
fn a_silent_controller_is_a_timeout_within_the_timeout() {
    let (mut controller, served) = setup();
    served.device().set_silent(true);
    let start = Instant::now();
    let err = controller.read_encoders().unwrap_err();
    let took = start.elapsed();
    eprintln!("timeout of {REPLY_TIMEOUT:?} took {took:?}");
    assert!(
        matches!(err, MotorError::Timeout { command: 'e', .. }),
        "{err}"
    );
    assert!(
        took >= REPLY_TIMEOUT && took < REPLY_TIMEOUT + Duration::from_millis(100),
        "took {took:?}"
    );
    // The silent device still carried the command out.
    assert!(controller.set_ticks_per_frame(4, 4).is_err());
    assert_eq!(served.device().targets(), (4, 4));
    served.device().set_silent(false);
    assert!(controller.read_encoders().is_ok());
    assert_eq!(controller.stats().timeouts, 2);
}

#[test]
fn a_garbling_controller_is_garbled() {
    let (mut controller, served) = setup();
    served.device().set_garbled(true);
    let err = controller.read_encoders().unwrap_err();
    assert!(
        matches!(
            err,
            MotorError::Garbled {
                command: 'e',
                reason: ReplyError::Unrecognised { .. }
            }
        ),
        "{err}"
    );
    assert!(matches!(
        controller.stop(),
        Err(MotorError::Garbled { command: 'm', .. })
    ));
    served.device().set_garbled(false);
    controller.stop().unwrap();
    assert_eq!(controller.stats().garbled, 2);
}

#[test]
fn the_auto_stop_fires_after_2_s_of_emulated_time() {
    let (mut controller, served) = setup();
    served.set_now(100.0);
    controller.set_ticks_per_frame(5, 5).unwrap();
    // 30 Hz frames by hand, encoders read over the wire (which is not a motor command).
    let mut frame = 0;
    let mut now = 100.0;
    while now <= 102.0 {
        served.set_now(now);
        assert_ne!(served.device().pid_frame(now), Pwm::default(), "at {now}");
        controller.read_encoders().unwrap();
        frame += 1;
        now = 100.0 + f64::from(frame) / 30.0;
    }
    served.set_now(now);
    assert_eq!(served.device().pid_frame(now), Pwm::default());
    assert!(!served.device().is_moving());
    assert_eq!(served.device().targets(), (0, 0));
    // A new m moves again.
    controller.set_ticks_per_frame(5, 5).unwrap();
    assert_ne!(served.device().pid_frame(now), Pwm::default());
}
