//! The rehearsal faults as they come due (`--fault`): a silent link, a faster drain, a gust,
//! the autopilot's own RTL or LAND, a pilot who takes over and hands the vehicle back.

use super::Autopilot;
use crate::faults::Fault;
use crate::firmware::{Behaviour, Firmware};
use mavlink::dialects::ardupilotmega::*;

impl Autopilot {
    /// Fires the faults whose time has come, and a pilot's hand-back.
    pub(super) fn faults_due(&mut self) {
        for k in 0..self.cfg.faults.len() {
            if self.fired[k] {
                continue;
            }
            let f = self.cfg.faults[k].clone();
            let Some(at) = f.at() else {
                self.fired[k] = true;
                continue;
            };
            if self.t < at {
                continue;
            }
            self.fired[k] = true;
            match f {
                Fault::Silent { seconds, .. } => {
                    tracing::warn!(t = self.t, seconds, "rehearsal: the link goes silent");
                    self.silent_until = self.t + seconds;
                }
                Fault::Drain { factor, .. } => {
                    self.say(
                        MavSeverity::MAV_SEVERITY_WARNING,
                        format!("rehearsal: the battery drains {factor}x"),
                    );
                    self.body.set_drain(factor);
                }
                Fault::Gust {
                    seconds,
                    speed,
                    toward,
                    ..
                } => {
                    tracing::warn!(t = self.t, seconds, speed, toward, "rehearsal: a gust");
                    self.body.gust(self.t, seconds, speed, toward);
                }
                Fault::Rtl { .. } | Fault::Land { .. } => {
                    let (b, name) = match f {
                        Fault::Rtl { .. } => (Behaviour::Rtl, "RTL"),
                        _ => (Behaviour::Land, "LAND"),
                    };
                    if let Some(m) = self.modes.first(b) {
                        self.say(
                            MavSeverity::MAV_SEVERITY_CRITICAL,
                            format!("Failsafe: {name} (rehearsal)"),
                        );
                        self.set_mode(m, "own failsafe");
                    }
                }
                Fault::Pilot { seconds, .. } => {
                    let pilot = self
                        .modes
                        .all()
                        .into_iter()
                        .rfind(|m| m.behaviour == Behaviour::Manual);
                    if let Some(m) = pilot {
                        self.say(
                            MavSeverity::MAV_SEVERITY_WARNING,
                            format!("Pilot took over: {} (rehearsal)", m.name),
                        );
                        self.set_mode(m, "pilot");
                        self.target = None;
                        self.handback_at = Some(self.t + seconds);
                    }
                }
                Fault::Refuse { .. } => {}
            }
        }
        if self.handback_at.is_some_and(|at| self.t >= at) {
            self.handback_at = None;
            let back = match self.cfg.firmware {
                Firmware::Ardupilot => Behaviour::Guided,
                Firmware::Px4 => Behaviour::Hold,
            };
            if let Some(m) = self.modes.first(back) {
                self.say(
                    MavSeverity::MAV_SEVERITY_WARNING,
                    format!("Pilot handed back: {} (rehearsal)", m.name),
                );
                self.set_mode(m, "pilot hands back");
            }
        }
    }
}
