//! Live progress: one line per vehicle, redrawn in place as bars or printed as plain lines,
//! written to the writer the binary hands in (standard error for `agcvg-planner sim`).

use super::Team;
use agcvg_shared::{Phase, VehicleKind, VehicleState};
use std::io::Write;
use std::sync::{Arc, Mutex};

/// Where the board writes (shared with the agents' forwarded log lines).
pub(super) type Out = Arc<Mutex<Box<dyn Write + Send>>>;

/// How progress is shown while a simulation runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BoardStyle {
    /// Bars redrawn in place (a terminal); the agents' own log lines are not forwarded.
    Bars,
    /// Plain lines, one per vehicle and segment; the agents' log lines forwarded.
    Lines,
    /// No progress; the agents' log lines forwarded.
    Off,
}

/// Live progress: one line per vehicle.
pub struct Board {
    rows: Vec<Row>,
    style: BoardStyle,
    out: Out,
    drawn: usize,
}

struct Row {
    vehicle: String,
    kind: VehicleKind,
    total: u32,
    end: f64,
    battery: f64,
    state: Option<VehicleState>,
    printed: Option<(u32, bool)>,
}

impl Board {
    /// A board drawing in `style` on `out`.
    pub fn new(style: BoardStyle, out: Box<dyn Write + Send>) -> Board {
        Board {
            rows: Vec::new(),
            style,
            out: Arc::new(Mutex::new(out)),
            drawn: 0,
        }
    }

    /// A line for the operator (before any bar is drawn).
    pub(super) fn say(&self, line: &str) {
        let _ = writeln!(self.out.lock().expect("board output"), "{line}");
    }

    /// Where the agents' log lines go: the board's output, unless bars are drawn there.
    pub(super) fn agent_logs(&self) -> Option<Out> {
        (self.style != BoardStyle::Bars).then(|| self.out.clone())
    }

    /// One row per vehicle of `teams`.
    pub(super) fn add_teams(&mut self, teams: &[Team]) {
        for t in teams {
            let segs = agcvg_planner::split(&t.plan, &t.name, 0);
            for v in &t.plan.vehicles {
                self.rows.push(Row {
                    vehicle: v.id.clone(),
                    kind: v.kind,
                    total: segs.iter().filter(|s| s.vehicle == v.id).count() as u32,
                    end: v.track.last().map_or(0.0, |p| p.t),
                    battery: t.plan.params.uav.battery,
                    state: None,
                    printed: None,
                });
            }
        }
    }

    pub(super) fn update(&mut self, st: VehicleState) {
        if let Some(r) = self.rows.iter_mut().find(|r| r.vehicle == st.vehicle) {
            r.state = Some(st);
        }
        if self.style == BoardStyle::Lines {
            self.plain();
        }
    }

    fn line(r: &Row, bar: bool) -> String {
        let Some(st) = &r.state else {
            return format!("{:<28} waiting for its agent", r.vehicle);
        };
        let frac = if st.phase == Phase::Done {
            1.0
        } else if r.end > 0.0 {
            (st.t / r.end).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let what = match st.phase {
            Phase::Executing => st.mode.name().to_string(),
            other => other.to_string(),
        };
        let battery = match r.kind {
            VehicleKind::Uav => format!(
                "battery {:>6.1} s ({:>3.0}%)",
                st.battery,
                st.battery / r.battery * 100.0
            ),
            VehicleKind::Ugv => format!("{:<20}", ""),
        };
        let progress = if bar {
            let n = 24;
            let full = (frac * n as f64).round() as usize;
            format!("[{}{}]", "#".repeat(full), "-".repeat(n - full))
        } else {
            String::new()
        };
        format!(
            "{:<28} {:<16} {} {} {:>3.0}%  segment {}/{}  t {:.1} s",
            r.vehicle,
            what,
            battery,
            progress,
            frac * 100.0,
            st.completed.min(r.total),
            r.total,
            st.t
        )
    }

    /// Plain lines: a vehicle's line when it finishes a segment or the mission.
    fn plain(&mut self) {
        let mut out = self.out.lock().expect("board output");
        for r in &mut self.rows {
            let Some(st) = &r.state else { continue };
            let key = (st.completed, st.phase == Phase::Done);
            if r.printed != Some(key) {
                r.printed = Some(key);
                let _ = writeln!(out, "{}", Board::line(r, false));
            }
        }
    }

    pub(super) fn draw(&mut self, last: bool) {
        if self.style != BoardStyle::Bars {
            return;
        }
        let mut out = self.out.lock().expect("board output");
        if self.drawn > 0 {
            let _ = write!(out, "\x1b[{}A", self.drawn);
        }
        for r in &self.rows {
            let _ = writeln!(out, "\x1b[2K{}", Board::line(r, true));
        }
        self.drawn = self.rows.len();
        if last {
            self.drawn = 0;
        }
        let _ = out.flush();
    }
}
