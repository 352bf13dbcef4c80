//! The onboard journal: every state the agent publishes, appended to a file before it is sent
//! (one checksummed postcard frame each, written straight to the file, so it survives a
//! SIGKILL of the agent; synced to disk at each rendezvous and at the end). The agent serves
//! it on `agcvg/<fleet>/vehicle/<vehicle>/journal`; the planner service rebuilds the vehicle's
//! record from it, so states lost on the link or while the service was down are not lost.
//!
//! The file: the magic `AGCVGJ3\n`, then frames of `length (u32 LE) | CRC-32 (u32 LE) of the
//! rest | wall clock (u64 LE, ms since the Unix epoch, when the state was written) | state
//! (postcard, `length` bytes)`. The wall clock is what lets a restarted agent count its own
//! downtime with nobody to ask (docs/runtime.md).
//!
//! A journal belongs to one run of a mission: an agent that starts a mission from its
//! beginning empties it, one that resumes appends. The journal's trusted part ends at the first
//! frame that is cut short or fails its checksum (a crash mid-write, a damaged disk): what
//! follows is set aside in `<journal>.<ms>.damaged` (kept for inspection, never read back) when
//! the journal is opened. A file of another format is set aside whole in `<journal>.<ms>.old`.

use agcvg_shared::{decode, encode, Message, Phase, VehicleState};
use std::io::Write;
use std::path::{Path, PathBuf};

/// The first bytes of a journal of this format.
pub const MAGIC: &[u8; 8] = b"AGCVGJ3\n";

/// Bytes of a frame before its state: length, checksum, wall clock.
const FRAME_HEAD: usize = 16;

/// An open journal and what it holds.
pub struct Journal {
    path: PathBuf,
    file: std::fs::File,
    states: Vec<VehicleState>,
    /// When each of `states` was written, ms since the Unix epoch (this machine's clock).
    walls: Vec<u64>,
}

pub use agcvg_shared::wall_ms;

fn io(path: &Path, e: std::io::Error) -> String {
    format!("journal {}: {e}", path.display())
}

impl Journal {
    /// Opens (or creates) the journal at `path` and reads its trusted part; what follows it
    /// (a frame cut short by a crash, damage) is set aside and cut off.
    pub fn open(path: &Path) -> Result<Journal, String> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| io(path, e))?;
        }
        if std::fs::symlink_metadata(path).is_ok_and(|m| m.file_type().is_symlink()) {
            return Err(format!(
                "journal {}: is a symbolic link (refused: a journal is never written through one)",
                path.display()
            ));
        }
        let bytes = match std::fs::read(path) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Vec::new(),
            Err(e) => return Err(io(path, e)),
        };
        let file = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .read(true)
            .write(true)
            .open(path)
            .map_err(|e| io(path, e))?;
        let read = frames(&bytes);
        let set_aside = |suffix: &str, from: usize| set_aside(path, suffix, &bytes[from..]);
        let (states, walls) = match read {
            Read::Foreign => {
                let aside = set_aside("old", 0)?;
                tracing::warn!(path = %path.display(), aside = %aside.display(), bytes = bytes.len(), "journal: not of this format (an older agent's, or not a journal): set aside, a new one begun");
                file.set_len(0).map_err(|e| io(path, e))?;
                (Vec::new(), Vec::new())
            }
            Read::Frames {
                states,
                walls,
                good,
                ..
            } => {
                if good < bytes.len() {
                    let aside = set_aside("damaged", good)?;
                    tracing::warn!(path = %path.display(), kept = states.len(), cut = bytes.len() - good, aside = %aside.display(), "journal: its trusted part ends at a frame cut short or failing its checksum; the rest is set aside");
                    file.set_len(good as u64).map_err(|e| io(path, e))?;
                }
                (states, walls)
            }
        };
        let mut j = Journal {
            path: path.to_path_buf(),
            file,
            states,
            walls,
        };
        use std::io::Seek;
        j.file
            .seek(std::io::SeekFrom::End(0))
            .map_err(|e| io(&j.path, e))?;
        if j.file.metadata().map_err(|e| io(&j.path, e))?.len() == 0 {
            j.file.write_all(MAGIC).map_err(|e| io(&j.path, e))?;
        }
        Ok(j)
    }

    /// The states a journal at `path` holds, read without opening it for writing (an agent may
    /// be appending to it): a torn last frame is left out, not cut off.
    pub fn read(path: &Path) -> Result<Vec<VehicleState>, String> {
        match std::fs::read(path) {
            Ok(b) => Ok(match frames(&b) {
                Read::Frames { states, .. } => states,
                Read::Foreign => Vec::new(),
            }),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Vec::new()),
            Err(e) => Err(io(path, e)),
        }
    }

    /// Everything a journal at `path` holds, for a person or a tool (`agcvg-planner journal
    /// dump`): each frame of its trusted part with its wall clock, and where and why that part
    /// ends. Read only; a file that is not a journal of this format is an error that says so.
    pub fn inspect(path: &Path) -> Result<Contents, String> {
        let bytes = std::fs::read(path).map_err(|e| io(path, e))?;
        match frames(&bytes) {
            Read::Foreign => Err(format!(
                "journal {}: not an agcvg journal of this format (it does not begin with {:?}; {} bytes){}",
                path.display(),
                String::from_utf8_lossy(MAGIC),
                bytes.len(),
                if bytes.starts_with(b"AGCVGJ") {
                    ": another version's journal"
                } else {
                    ""
                }
            )),
            Read::Frames {
                states,
                walls,
                good,
                end,
            } => Ok(Contents {
                frames: walls.into_iter().zip(states).collect(),
                bytes: bytes.len(),
                trusted: good,
                end,
            }),
        }
    }

    /// Empties the journal: a mission starting from its beginning. What it held (an earlier
    /// run's execution) is kept first, renamed `<journal>.<ms since the Unix epoch>.prev`, and
    /// returned.
    pub fn start_fresh(&mut self) -> Result<Option<PathBuf>, String> {
        let kept = match self.states.is_empty() {
            true => None,
            false => {
                let bytes = std::fs::read(&self.path).map_err(|e| io(&self.path, e))?;
                let aside = set_aside(&self.path, "prev", &bytes)?;
                tracing::warn!(path = %self.path.display(), kept = %aside.display(), states = self.states.len(), "journal: an earlier run's states kept aside; this run starts a journal of its own");
                Some(aside)
            }
        };
        self.file.set_len(0).map_err(|e| io(&self.path, e))?;
        use std::io::Seek;
        self.file
            .seek(std::io::SeekFrom::Start(0))
            .map_err(|e| io(&self.path, e))?;
        self.file.write_all(MAGIC).map_err(|e| io(&self.path, e))?;
        self.states.clear();
        self.walls.clear();
        Ok(kept)
    }

    /// Appends one state (synced to disk when it is not a plain progress report).
    pub fn append(&mut self, st: &VehicleState) -> Result<(), String> {
        let wall = wall_ms();
        self.file
            .write_all(&frame(st, wall))
            .map_err(|e| io(&self.path, e))?;
        if st.phase != Phase::Executing {
            self.file.sync_data().map_err(|e| io(&self.path, e))?;
        }
        self.states.push(st.clone());
        self.walls.push(wall);
        Ok(())
    }

    /// The last state of `mission` and when it was written (ms since the Unix epoch).
    pub fn last(&self, mission: &str) -> Option<(VehicleState, u64)> {
        self.states
            .iter()
            .zip(&self.walls)
            .rev()
            .find(|(s, _)| s.mission == mission)
            .map(|(s, w)| (s.clone(), *w))
    }

    /// The states of `mission`, in the order they were published.
    pub fn states(&self, mission: &str) -> Vec<VehicleState> {
        self.states
            .iter()
            .filter(|s| s.mission == mission)
            .cloned()
            .collect()
    }
}

/// Keeps `bytes` beside the journal at `path`, in `<journal>.<ms since the Unix epoch>.<suffix>`:
/// a new file each time (never one that exists, nor through a symbolic link).
fn set_aside(path: &Path, suffix: &str, bytes: &[u8]) -> Result<PathBuf, String> {
    let mut ms = wall_ms();
    loop {
        let aside = PathBuf::from(format!("{}.{ms}.{suffix}", path.display()));
        match std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&aside)
        {
            Ok(mut f) => {
                f.write_all(bytes).map_err(|e| io(&aside, e))?;
                f.sync_data().map_err(|e| io(&aside, e))?;
                return Ok(aside);
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => ms += 1,
            Err(e) => return Err(io(&aside, e)),
        }
    }
}

/// One frame of `st`, written at `wall`.
fn frame(st: &VehicleState, wall: u64) -> Vec<u8> {
    let body = encode(st);
    let mut rest = Vec::with_capacity(body.len() + 8);
    rest.extend_from_slice(&wall.to_le_bytes());
    rest.extend_from_slice(&body);
    let mut f = Vec::with_capacity(rest.len() + 8);
    f.extend_from_slice(&(body.len() as u32).to_le_bytes());
    f.extend_from_slice(&crc32fast::hash(&rest).to_le_bytes());
    f.extend_from_slice(&rest);
    f
}

/// A journal's contents, as [`Journal::inspect`] reads them.
#[derive(Clone, Debug, PartialEq)]
pub struct Contents {
    /// The trusted part's frames: when each was written (ms since the Unix epoch, the
    /// writing machine's clock) and its state.
    pub frames: Vec<(u64, VehicleState)>,
    /// The file's size, bytes.
    pub bytes: usize,
    /// Bytes of the trusted part (the magic included).
    pub trusted: usize,
    /// Where and why the trusted part ends.
    pub end: End,
}

/// Where a journal's trusted part ends. An agent that opens the journal sets aside whatever
/// follows it (`<journal>.<ms>.damaged`).
#[derive(Clone, Debug, PartialEq)]
pub enum End {
    /// At the end of the file: every byte is a whole frame.
    Whole,
    /// At a frame cut short at byte `at`: a crash mid-write (the usual end after a SIGKILL).
    Torn {
        /// Offset of the frame.
        at: usize,
    },
    /// At a frame at byte `at` whose checksum fails: damage.
    Checksum {
        /// Offset of the frame.
        at: usize,
    },
    /// At a frame at byte `at` whose checksum holds but whose state does not decode: written
    /// by another version, or not by an agent.
    Undecodable {
        /// Offset of the frame.
        at: usize,
        /// The decoder's message.
        message: String,
    },
}

impl std::fmt::Display for End {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            End::Whole => write!(f, "whole: every byte is a whole frame"),
            End::Torn { at } => write!(
                f,
                "a frame cut short at byte {at} (a crash mid-write: what the agent wrote last)"
            ),
            End::Checksum { at } => {
                write!(f, "a frame at byte {at} fails its checksum (damaged)")
            }
            End::Undecodable { at, message } => write!(
                f,
                "a frame at byte {at} passes its checksum but its state does not decode: {message}"
            ),
        }
    }
}

/// What a journal's bytes hold.
enum Read {
    /// Not a journal of this format (an empty file is one, with no frames).
    Foreign,
    /// The states of the trusted part, when each was written, how many bytes it has and why
    /// it ends there.
    Frames {
        states: Vec<VehicleState>,
        walls: Vec<u64>,
        good: usize,
        end: End,
    },
}

/// The trusted part of a journal's bytes: up to the first frame that is cut short, fails its
/// checksum or does not decode.
fn frames(bytes: &[u8]) -> Read {
    if bytes.is_empty() {
        return Read::Frames {
            states: Vec::new(),
            walls: Vec::new(),
            good: 0,
            end: End::Whole,
        };
    }
    if !bytes.starts_with(MAGIC) {
        return Read::Foreign;
    }
    let (mut states, mut walls) = (Vec::new(), Vec::new());
    let mut at = MAGIC.len();
    let end = loop {
        if at == bytes.len() {
            break End::Whole;
        }
        if at + FRAME_HEAD > bytes.len() {
            break End::Torn { at };
        }
        let word = |i: usize| u32::from_le_bytes(bytes[i..i + 4].try_into().expect("4 bytes"));
        let n = word(at) as usize;
        let crc = word(at + 4);
        let Some(rest) = bytes.get(at + 8..at + FRAME_HEAD + n) else {
            break End::Torn { at };
        };
        if crc32fast::hash(rest) != crc {
            break End::Checksum { at };
        }
        let wall = u64::from_le_bytes(rest[..8].try_into().expect("8 bytes"));
        match decode::<VehicleState>(&VehicleState::encoding(), &rest[8..]) {
            Ok(st) => {
                states.push(st);
                walls.push(wall);
            }
            Err(e) => {
                break End::Undecodable {
                    at,
                    message: e.to_string(),
                }
            }
        }
        at += FRAME_HEAD + n;
    };
    Read::Frames {
        states,
        walls,
        good: at,
        end,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use agcvg_shared::Mode;

    fn st(t: f64, phase: Phase) -> VehicleState {
        VehicleState {
            mission: "m".into(),
            vehicle: "uav1".into(),
            completed: 0,
            point: None,
            t,
            x: 1.0,
            y: 2.0,
            mode: Mode::Cover,
            battery: 40.0,
            margin: None,
            phase,
            delay: 0.0,
            executed: vec![],
            rendezvous: vec![],
            start_ms: None,
            commands: Vec::new(),
        }
    }

    /// The one file in `dir` whose name ends in `suffix`.
    fn only(dir: &Path, suffix: &str) -> PathBuf {
        let found: Vec<PathBuf> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.to_string_lossy().ends_with(suffix))
            .collect();
        assert_eq!(found.len(), 1, "{found:?}");
        found[0].clone()
    }

    #[test]
    fn a_journal_survives_reopening_and_a_torn_frame() {
        let dir = std::env::temp_dir().join(format!("agcvg-journal-{}", std::process::id()));
        let path = dir.join("uav1.journal");
        let _ = std::fs::remove_dir_all(&dir);
        let mut j = Journal::open(&path).unwrap();
        j.append(&st(1.0, Phase::Executing)).unwrap();
        j.append(&st(2.0, Phase::Done)).unwrap();
        drop(j);
        // A crash in the middle of a frame.
        let mut f = std::fs::OpenOptions::new()
            .append(true)
            .open(&path)
            .unwrap();
        f.write_all(&[200, 0, 0, 0, 1, 2]).unwrap();
        drop(f);
        let mut j = Journal::open(&path).unwrap();
        assert_eq!(j.states("m").len(), 2);
        assert!(j.states("other").is_empty());
        j.append(&st(3.0, Phase::Executing)).unwrap();
        drop(j);
        let mut j = Journal::open(&path).unwrap();
        let ts: Vec<f64> = j.states("m").iter().map(|s| s.t).collect();
        assert_eq!(ts, vec![1.0, 2.0, 3.0]);
        let kept = j.start_fresh().unwrap().expect("the earlier run kept");
        drop(j);
        assert!(Journal::open(&path).unwrap().states("m").is_empty());
        // The earlier run is not lost: its three states are in the file set aside.
        let ts: Vec<f64> = Journal::read(&kept).unwrap().iter().map(|s| s.t).collect();
        assert_eq!(ts, vec![1.0, 2.0, 3.0]);
        // An empty journal started afresh keeps nothing aside.
        assert!(Journal::open(&path)
            .unwrap()
            .start_fresh()
            .unwrap()
            .is_none());
        std::fs::remove_dir_all(&dir).ok();
    }

    /// One byte changed in the second of three frames: the trusted part ends before it (the
    /// state it held, and the good one after it, are not believed), the rest is set aside in
    /// `.damaged`, and appending goes on after the trusted part. The wall clock of each frame
    /// comes back.
    #[test]
    fn a_damaged_frame_ends_the_trusted_part() {
        let dir = std::env::temp_dir().join(format!("agcvg-journal-crc-{}", std::process::id()));
        let path = dir.join("ugv1.journal");
        let _ = std::fs::remove_dir_all(&dir);
        let before = wall_ms();
        let mut j = Journal::open(&path).unwrap();
        for t in [1.0, 2.0, 3.0] {
            j.append(&st(t, Phase::Executing)).unwrap();
        }
        let (last, wall) = j.last("m").unwrap();
        assert_eq!(last.t, 3.0);
        assert!(wall >= before && wall <= wall_ms(), "{wall}");
        drop(j);
        let mut bytes = std::fs::read(&path).unwrap();
        let one = (bytes.len() - MAGIC.len()) / 3;
        // A byte of the second frame's state, flipped.
        bytes[MAGIC.len() + one + FRAME_HEAD + 3] ^= 0x40;
        std::fs::write(&path, &bytes).unwrap();
        assert_eq!(
            Journal::read(&path).unwrap().len(),
            1,
            "read leaves it out too"
        );
        let seen = Journal::inspect(&path).unwrap();
        assert_eq!(seen.frames.len(), 1);
        assert_eq!(seen.frames[0].1.t, 1.0);
        assert_eq!(seen.bytes, bytes.len());
        assert_eq!(seen.trusted, MAGIC.len() + one);
        assert_eq!(
            seen.end,
            End::Checksum {
                at: MAGIC.len() + one
            }
        );
        // Cut short inside the first frame: torn there, nothing trusted.
        std::fs::write(dir.join("torn"), &bytes[..MAGIC.len() + one - 1]).unwrap();
        let torn = Journal::inspect(&dir.join("torn")).unwrap();
        assert_eq!(
            (torn.frames.len(), torn.end),
            (0, End::Torn { at: MAGIC.len() })
        );
        std::fs::remove_file(dir.join("torn")).unwrap();
        let mut j = Journal::open(&path).unwrap();
        let ts: Vec<f64> = j.states("m").iter().map(|s| s.t).collect();
        assert_eq!(ts, vec![1.0]);
        let aside = std::fs::read(only(&dir, ".damaged")).unwrap();
        assert_eq!(
            aside.len(),
            2 * one,
            "the two frames from the damage on, kept"
        );
        j.append(&st(4.0, Phase::Executing)).unwrap();
        drop(j);
        let ts: Vec<f64> = Journal::read(&path).unwrap().iter().map(|s| s.t).collect();
        assert_eq!(ts, vec![1.0, 4.0]);
        assert_eq!(Journal::inspect(&path).unwrap().end, End::Whole);
        std::fs::remove_dir_all(&dir).ok();
    }

    /// A file of another format (an older agent's journal, junk) is set aside whole in `.old`
    /// and a new journal begun: nothing in it is taken for a state.
    #[test]
    fn a_journal_of_another_format_is_set_aside() {
        let dir = std::env::temp_dir().join(format!("agcvg-journal-old-{}", std::process::id()));
        let path = dir.join("uav1.journal");
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let old = [&8u32.to_le_bytes()[..], b"12345678"].concat();
        std::fs::write(&path, &old).unwrap();
        assert!(Journal::read(&path).unwrap().is_empty());
        let e = Journal::inspect(&path).unwrap_err();
        assert!(e.contains("not an agcvg journal"), "{e}");
        let j = Journal::open(&path).unwrap();
        assert!(j.states("m").is_empty());
        drop(j);
        assert_eq!(std::fs::read(only(&dir, ".old")).unwrap(), old);
        assert_eq!(std::fs::read(&path).unwrap(), MAGIC);
        std::fs::remove_dir_all(&dir).ok();
    }
}
