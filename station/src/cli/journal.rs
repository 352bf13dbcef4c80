//! `journal dump`: an agent's onboard journal as a person or a tool reads it.

use super::emit;
use agcvg_agent::journal::{Contents, End, Journal};
use agcvg_shared::{fixed, VehicleState};
use anyhow::{anyhow, bail, Result};
use std::path::PathBuf;

/// Read an agent's onboard journal (`agcvg-agent --journal`; docs/runtime.md): every state it
/// holds, in the order the agent wrote them.
#[derive(clap::Args)]
pub struct JournalArgs {
    #[command(subcommand)]
    command: JournalCommand,
}

#[derive(clap::Subcommand)]
enum JournalCommand {
    /// Print every state of a journal file, a line each (or as JSON), then where its trusted
    /// part ends and why. Read only: a journal an agent is writing can be dumped. Exits 1 when
    /// the file is not a journal or its trusted part ends at damage (a checksum that fails, a
    /// state that does not decode), after printing what it trusts; a last frame cut short (what
    /// a killed agent leaves) is said and is not an error.
    Dump(DumpArgs),
}

#[derive(clap::Args)]
struct DumpArgs {
    /// The journal (`<vehicle>.journal`, or a `.prev` kept from an earlier run).
    file: PathBuf,
    /// One JSON document on stdout: `file`, `bytes`, `trusted` (bytes), `end` (`kind`: whole,
    /// torn, checksum or undecodable; `at`, the frame's byte offset; `message`), `frames`
    /// (each `wall_ms` and `state`, the JSON form of the `state` wire message,
    /// docs/schemas/state.v8.json) and `time_reversals` (frames whose mission time is earlier
    /// than the previous state's of the same mission).
    #[arg(long)]
    json: bool,
    /// Only the states of this mission.
    #[arg(long, value_name = "ID")]
    mission: Option<String>,
}

impl JournalArgs {
    pub fn run(self) -> Result<()> {
        match self.command {
            JournalCommand::Dump(a) => a.run(),
        }
    }
}

/// Frames (by index) whose mission time is earlier than the previous state's of its mission.
fn reversals(frames: &[(u64, VehicleState)]) -> Vec<usize> {
    let mut last: std::collections::HashMap<&str, f64> = Default::default();
    let mut back = Vec::new();
    for (k, (_, st)) in frames.iter().enumerate() {
        if let Some(prev) = last.insert(&st.mission, st.t) {
            if st.t < prev - 1e-9 {
                back.push(k);
            }
        }
    }
    back
}

impl DumpArgs {
    fn run(self) -> Result<()> {
        let mut c = Journal::inspect(&self.file).map_err(|e| anyhow!(e))?;
        if let Some(m) = &self.mission {
            c.frames.retain(|(_, st)| &st.mission == m);
        }
        let back = reversals(&c.frames);
        if self.json {
            emit(&(serde_json::to_string_pretty(&self.document(&c, &back))? + "\n"))?;
        } else {
            emit(&table(&c, &back))?;
        }
        let name = self.file.display();
        eprintln!(
            "{name}: {} states in {} bytes; its trusted part ({} bytes) ends {}",
            c.frames.len(),
            c.bytes,
            c.trusted,
            c.end
        );
        if let Some(&k) = back.first() {
            eprintln!(
                "{name}: mission time goes back at {} frames (first at frame {k}: {} s after {} s)",
                back.len(),
                fixed(c.frames[k].1.t, 3),
                fixed(c.frames[k - 1].1.t, 3)
            );
        }
        match c.end {
            End::Whole | End::Torn { .. } => Ok(()),
            End::Checksum { .. } | End::Undecodable { .. } => {
                bail!("{name}: damaged after its first {} states", c.frames.len())
            }
        }
    }

    fn document(&self, c: &Contents, back: &[usize]) -> serde_json::Value {
        let (kind, at, message) = match &c.end {
            End::Whole => ("whole", None, None),
            End::Torn { at } => ("torn", Some(*at), None),
            End::Checksum { at } => ("checksum", Some(*at), None),
            End::Undecodable { at, message } => ("undecodable", Some(*at), Some(message)),
        };
        let frames: Vec<serde_json::Value> = c
            .frames
            .iter()
            .map(|(wall, st)| serde_json::json!({ "wall_ms": wall, "state": st }))
            .collect();
        serde_json::json!({
            "file": self.file.display().to_string(),
            "bytes": c.bytes,
            "trusted": c.trusted,
            "end": { "kind": kind, "at": at, "message": message },
            "frames": frames,
            "time_reversals": back,
        })
    }
}

/// A line per state: frame, wall seconds after the first frame, mission, segment and point,
/// mission time (`<` where it goes back), mode, position, battery, delay, phase.
fn table(c: &Contents, back: &[usize]) -> String {
    let mut out = format!(
        "{:>6} {:>10} {:<14} {:>9} {:>10}  {:<8} {:>10} {:>10} {:>9} {:>8}  phase\n",
        "frame", "wall_s", "mission", "seg.pt", "t_s", "mode", "x_m", "y_m", "battery", "delay"
    );
    let first = c.frames.first().map_or(0, |(w, _)| *w);
    for (k, (wall, st)) in c.frames.iter().enumerate() {
        let point = st.point.map_or("-".to_string(), |p| p.to_string());
        let mark = if back.binary_search(&k).is_ok() {
            "<"
        } else {
            " "
        };
        out += &format!(
            "{k:>6} {:>10} {:<14} {:>9} {:>9}{mark}  {:<8} {:>10} {:>10} {:>9} {:>8}  {}\n",
            fixed(wall.saturating_sub(first) as f64 / 1000.0, 3),
            st.mission,
            format!("{}.{point}", st.completed),
            fixed(st.t, 2),
            st.mode.name(),
            fixed(st.x, 2),
            fixed(st.y, 2),
            fixed(st.battery, 1),
            fixed(st.delay, 1),
            st.phase
        );
    }
    out
}
