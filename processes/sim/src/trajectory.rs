//! The ground-truth trajectory `floe-sim --trajectory FILE` writes: CSV with the header
//! [`HEADER`] and one row `episode,tick,x,y,theta` per tick, each float in Rust's shortest
//! round-trip form, so that [`read`] gives back the very bits the simulator had.
//!
//! ```
//! use floe_sim::trajectory::{self, PoseRow};
//! let text = format!("{}\n0,0,1.0,2.5,0.1\n0,1,1.015,2.5,0.1\n", trajectory::HEADER);
//! let rows = trajectory::parse(&text).unwrap();
//! assert_eq!(rows[1], PoseRow { episode: 0, tick: 1, x: 1.015, y: 2.5, theta: 0.1 });
//! assert!(trajectory::parse("episode,tick,x,y,theta\n0,0,1.0,oops,0.1\n").is_err());
//! ```

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::SimCore;

/// The first line of a trajectory file.
pub const HEADER: &str = "episode,tick,x,y,theta";

/// One row: the robot's true pose at a tick of an episode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseRow {
    pub episode: u32,
    pub tick: u64,
    pub x: f32,
    pub y: f32,
    pub theta: f32,
}

impl PoseRow {
    /// `[x, y, theta]` as bit patterns, for exact comparisons.
    pub fn bits(&self) -> [u32; 3] {
        [self.x.to_bits(), self.y.to_bits(), self.theta.to_bits()]
    }
}

/// A trajectory file that cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum TrajectoryError {
    #[error("cannot read the trajectory {}: {cause}", path.display())]
    Read {
        path: PathBuf,
        #[source]
        cause: std::io::Error,
    },
    #[error("cannot write the trajectory {}: {cause}", path.display())]
    Write {
        path: PathBuf,
        #[source]
        cause: std::io::Error,
    },
    #[error("trajectory: line 1 is {found:?}, expected the header {HEADER:?}")]
    Header { found: String },
    #[error("trajectory line {line}: {what} ({text:?})")]
    Row {
        line: usize,
        what: &'static str,
        text: String,
    },
}

/// Writes the current pose of `core` as one row. Formatting floats into a buffered writer
/// allocates nothing.
pub fn write_row(w: &mut impl std::io::Write, core: &SimCore) -> std::io::Result<()> {
    let p = core.world().pose();
    writeln!(
        w,
        "{},{},{:?},{:?},{:?}",
        core.episode(),
        core.world().tick(),
        p.x,
        p.y,
        p.theta
    )
}

/// A trajectory file being written: [`HEADER`] first, then [`write_row`]s through a 64 KiB
/// buffer (so a tick's row costs no system call and no allocation).
#[derive(Debug)]
pub struct Writer {
    path: PathBuf,
    out: std::io::BufWriter<std::fs::File>,
}

impl Writer {
    /// Creates (truncates) `path` and writes the header.
    pub fn create(path: &Path) -> Result<Self, TrajectoryError> {
        let fail = |cause| TrajectoryError::Write {
            path: path.to_path_buf(),
            cause,
        };
        let file = std::fs::File::create(path).map_err(fail)?;
        let mut out = std::io::BufWriter::with_capacity(1 << 16, file);
        writeln!(out, "{HEADER}").map_err(fail)?;
        Ok(Self {
            path: path.to_path_buf(),
            out,
        })
    }

    /// One row: the pose of `core` now.
    pub fn write_pose(&mut self, core: &SimCore) -> Result<(), TrajectoryError> {
        write_row(&mut self.out, core).map_err(|cause| self.error(cause))
    }

    /// Writes what is buffered to the file.
    pub fn flush(&mut self) -> Result<(), TrajectoryError> {
        self.out.flush().map_err(|cause| self.error(cause))
    }

    fn error(&self, cause: std::io::Error) -> TrajectoryError {
        TrajectoryError::Write {
            path: self.path.clone(),
            cause,
        }
    }
}

/// Reads a trajectory file.
pub fn read(path: &Path) -> Result<Vec<PoseRow>, TrajectoryError> {
    let text = std::fs::read_to_string(path).map_err(|cause| TrajectoryError::Read {
        path: path.to_path_buf(),
        cause,
    })?;
    parse(&text)
}

/// Parses a trajectory's text (header first; an empty text is an empty trajectory).
pub fn parse(text: &str) -> Result<Vec<PoseRow>, TrajectoryError> {
    let mut lines = text.lines();
    match lines.next() {
        None => return Ok(Vec::new()),
        Some(h) if h.trim_end() == HEADER => {}
        Some(h) => {
            return Err(TrajectoryError::Header {
                found: h.chars().take(80).collect(),
            });
        }
    }
    lines
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(k, l)| parse_row(l).map_err(|what| row_error(k + 2, what, l)))
        .collect()
}

fn row_error(line: usize, what: &'static str, text: &str) -> TrajectoryError {
    TrajectoryError::Row {
        line,
        what,
        text: text.chars().take(120).collect(),
    }
}

fn parse_row(l: &str) -> Result<PoseRow, &'static str> {
    let mut f = l.trim_end().split(',');
    let mut next = |what| f.next().ok_or(what);
    let episode = next("no episode")?.parse().map_err(|_| "bad episode")?;
    let tick = next("no tick")?.parse().map_err(|_| "bad tick")?;
    let x = next("no x")?.parse().map_err(|_| "bad x")?;
    let y = next("no y")?.parse().map_err(|_| "bad y")?;
    let theta = next("no theta")?.parse().map_err(|_| "bad theta")?;
    if f.next().is_some() {
        return Err("more than five fields");
    }
    Ok(PoseRow {
        episode,
        tick,
        x,
        y,
        theta,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use sim::robot::WheelSpeeds;
    use sim::scenario::Scenario;

    #[test]
    fn written_rows_read_back_bit_for_bit() {
        let mut core = SimCore::new(Scenario::load("club-room").unwrap(), 3);
        core.start_episode(1);
        let mut text = format!("{HEADER}\n").into_bytes();
        let mut poses = Vec::new();
        for _ in 0..30 {
            write_row(&mut text, &core).unwrap();
            poses.push(core.world().pose());
            core.apply(WheelSpeeds {
                left: 2.9,
                right: 3.1,
            });
        }
        let rows = parse(std::str::from_utf8(&text).unwrap()).unwrap();
        assert_eq!(rows.len(), 30);
        for (k, (r, p)) in rows.iter().zip(&poses).enumerate() {
            assert_eq!((r.episode, r.tick), (1, k as u64));
            assert_eq!(r.bits(), [p.x.to_bits(), p.y.to_bits(), p.theta.to_bits()]);
        }
    }

    #[test]
    fn bad_files_say_where() {
        assert!(matches!(
            parse("x,y\n0,0,1,2,3\n"),
            Err(TrajectoryError::Header { .. })
        ));
        let e = parse("episode,tick,x,y,theta\n0,0,1,2,3\n0,1,1,2\n").unwrap_err();
        assert!(
            e.to_string().contains("line 3") && e.to_string().contains("no theta"),
            "{e}"
        );
        assert!(parse("episode,tick,x,y,theta\n0,0,1,2,3,4\n").is_err());
        assert!(matches!(
            read(Path::new("/nonexistent/floe.csv")),
            Err(TrajectoryError::Read { .. })
        ));
        assert_eq!(parse("").unwrap(), Vec::new());
    }
}
