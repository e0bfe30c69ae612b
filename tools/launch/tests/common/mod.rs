//! Helpers the supervisor's test binaries share.

/// Kills (SIGKILL) these processes when it drops during a panic, so a failing test leaves
/// nothing behind (after a pass they are gone, and their pids may be someone else's).
pub struct KillOnDrop(pub Vec<u32>);

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            return;
        }
        for &pid in &self.0 {
            if let Ok(pid) = i32::try_from(pid) {
                let _ = nix::sys::signal::kill(
                    nix::unistd::Pid::from_raw(pid),
                    nix::sys::signal::Signal::SIGKILL,
                );
            }
        }
    }
}
