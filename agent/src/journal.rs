//! The onboard journal: every state the agent publishes, appended to a file before it is sent
//! (a length-prefixed postcard frame each, written straight to the file, so it survives a
//! SIGKILL of the agent; synced to disk at each rendezvous and at the end). The agent serves
//! it on `agcvg/<fleet>/vehicle/<vehicle>/journal`; the planner service rebuilds the vehicle's
//! record from it, so states lost on the link or while the service was down are not lost.
//!
//! A journal belongs to one run of a mission: an agent that starts a mission from its
//! beginning empties it, one that resumes appends. A frame cut short by a crash is dropped
//! when the journal is opened.

use agcvg_shared::{decode, encode, Message, Phase, VehicleState};
use std::io::Write;
use std::path::{Path, PathBuf};

/// An open journal and what it holds.
pub struct Journal {
    path: PathBuf,
    file: std::fs::File,
    states: Vec<VehicleState>,
}

fn io(path: &Path, e: std::io::Error) -> String {
    format!("journal {}: {e}", path.display())
}

impl Journal {
    /// Opens (or creates) the journal at `path` and reads what it holds; a torn last frame is
    /// cut off.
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
        let (states, good) = frames(&bytes);
        let file = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .read(true)
            .write(true)
            .open(path)
            .map_err(|e| io(path, e))?;
        if good < bytes.len() {
            tracing::warn!(path = %path.display(), kept = states.len(), cut = bytes.len() - good, "journal: a torn last frame cut off");
            file.set_len(good as u64).map_err(|e| io(path, e))?;
        }
        let mut j = Journal {
            path: path.to_path_buf(),
            file,
            states,
        };
        use std::io::Seek;
        j.file
            .seek(std::io::SeekFrom::End(0))
            .map_err(|e| io(&j.path, e))?;
        Ok(j)
    }

    /// The states a journal at `path` holds, read without opening it for writing (an agent may
    /// be appending to it): a torn last frame is left out, not cut off.
    pub fn read(path: &Path) -> Result<Vec<VehicleState>, String> {
        match std::fs::read(path) {
            Ok(b) => Ok(frames(&b).0),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Vec::new()),
            Err(e) => Err(io(path, e)),
        }
    }

    /// Empties the journal: a mission starting from its beginning.
    pub fn start_fresh(&mut self) -> Result<(), String> {
        self.file.set_len(0).map_err(|e| io(&self.path, e))?;
        use std::io::Seek;
        self.file
            .seek(std::io::SeekFrom::Start(0))
            .map_err(|e| io(&self.path, e))?;
        self.states.clear();
        Ok(())
    }

    /// Appends one state (synced to disk when it is not a plain progress report).
    pub fn append(&mut self, st: &VehicleState) -> Result<(), String> {
        let body = encode(st);
        let mut frame = Vec::with_capacity(body.len() + 4);
        frame.extend_from_slice(&(body.len() as u32).to_le_bytes());
        frame.extend_from_slice(&body);
        self.file.write_all(&frame).map_err(|e| io(&self.path, e))?;
        if st.phase != Phase::Executing {
            self.file.sync_data().map_err(|e| io(&self.path, e))?;
        }
        self.states.push(st.clone());
        Ok(())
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

/// The states of a journal's bytes, and how many bytes of whole, decodable frames there are.
fn frames(bytes: &[u8]) -> (Vec<VehicleState>, usize) {
    let mut out = Vec::new();
    let mut at = 0;
    while at + 4 <= bytes.len() {
        let n = u32::from_le_bytes(bytes[at..at + 4].try_into().expect("4 bytes")) as usize;
        let Some(body) = bytes.get(at + 4..at + 4 + n) else {
            break;
        };
        match decode::<VehicleState>(&VehicleState::encoding(), body) {
            Ok(st) => out.push(st),
            Err(_) => break,
        }
        at += 4 + n;
    }
    (out, at)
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
        }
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
        j.start_fresh().unwrap();
        drop(j);
        assert!(Journal::open(&path).unwrap().states("m").is_empty());
        std::fs::remove_dir_all(&dir).ok();
    }
}
