//! The autopilot takes over: its own failsafe (RTL, LAND) or a pilot switches it to a mode the
//! agent did not ask for, or its link goes silent (nothing commanded reaches it). The agent then commands nothing, says so as [`Phase::TakenOver`]
//! every wall second (the ground station plans the rest of a UAV's mission from the sortie's
//! rendezvous on as soon as it reads it, the web view shows it), and waits until the autopilot
//! is handed back (its guided mode again). Then a UAV taken over in the air and handed back
//! there leaves its sortie as its failsafe does (straight to its UGV); a UAV taken over on its
//! UGV's pad, and a UGV, go on, late, from the next point; a step that was not under way along
//! the track (a landing, a wait) is taken again. A UAV taken over in the air and landed by it
//! (its RTL or LAND, a pilot; away from its UGV) cannot go on: that is an error that says so,
//! once it is on the ground.

use super::{AgentError, Executor, Leg, Step};
use agcvg_shared::{Phase, Takeover, VehicleKind};
use std::time::Duration;

/// How often (wall clock) a vehicle taken over says so, and looks whether it was handed back.
const EVERY: Duration = Duration::from_secs(1);

impl Executor<'_> {
    /// `step` failed with `why` because the autopilot took the vehicle over (`by`): waits for
    /// the hand-back and returns the step to go on with.
    pub(super) async fn taken_over(
        &mut self,
        leg: &mut Leg,
        step: Step,
        by: Takeover,
        why: String,
    ) -> Result<Step, AgentError> {
        let me = self.link.me().to_string();
        let uav = self.progress.kind == VehicleKind::Uav;
        let index = leg.rv.map_or(self.progress.seq, |(_, r)| r.index as u32);
        let point = self.progress.point.unwrap_or(0);
        let pack = if uav { self.body.measured_pack() } else { None };
        let in_the_air = uav && self.body.meter.mode.airborne();
        tracing::warn!(
            vehicle = me,
            index,
            point,
            by = by.name(),
            pack_s = pack,
            error = %why,
            "the autopilot took the vehicle over: the agent commands nothing until it is handed back (its guided mode again){}",
            if in_the_air {
                "; the ground station plans the rest from this sortie's rendezvous"
            } else {
                ""
            }
        );
        let began = tokio::time::Instant::now();
        let mut was = by;
        while let Some(by) = self.body.taken_over() {
            if by != was {
                // Heard again in its own failsafe's mode, a pilot after a failsafe, silent.
                tracing::warn!(
                    vehicle = me,
                    by = by.name(),
                    "the autopilot is still not the agent's"
                );
                was = by;
            }
            let phase = Phase::TakenOver {
                index,
                point,
                by,
                pack,
            };
            let now = self.clock.now();
            let here = self.body.position();
            self.publish(now, here, phase, vec![]).await?;
            if in_the_air && self.body.reported_airborne() == Some(false) {
                // Landed by its autopilot (LAND, RTL, a pilot), off its UGV: no hand-back
                // takes it on from there.
                return Err(landed_off_ugv(was, index, here));
            }
            tokio::time::sleep(EVERY).await;
        }
        let airborne = self.body.take_back();
        // The battery the autopilot flew on meanwhile counts before the failsafe's next look
        // (before, its margin counted from the last point reached before the take-over).
        let now = self.clock.now();
        self.body.count_until(&leg.seg, now);
        tracing::warn!(
            vehicle = me,
            index,
            after_s = began.elapsed().as_secs_f64(),
            airborne,
            "the autopilot was handed back: the agent commands it again"
        );
        let next = self.progress.point.map_or(0, |p| p as usize + 1);
        match step {
            // Landed and handed back within one look.
            Step::Drive { .. } if in_the_air && !airborne => {
                Err(landed_off_ugv(was, index, self.body.position()))
            }
            Step::Drive { .. } => {
                // A UAV leaves its sortie at the next point's check (none left: it flies on to
                // the rendezvous point); a UGV goes on, late.
                let from = next.min(leg.last_play + 1);
                self.progress.leave_sortie = in_the_air && from <= leg.last_play;
                Ok(Step::Drive { from })
            }
            other => Ok(other),
        }
    }
}

/// The error of a UAV its autopilot (`by`) took over on the way to rendezvous `index` and
/// landed at `here`, off its UGV.
fn landed_off_ugv(by: Takeover, index: u32, here: agcvg_shared::Point) -> AgentError {
    AgentError::Vehicle(format!(
        "the autopilot ({}) took the UAV over on the way to rendezvous {index} and landed it at ({:.1}, {:.1}), not on its UGV: the agent does not fly a mission from there; put it on the UGV's pad and restart its agent",
        by.name(),
        here.x,
        here.y
    ))
}
