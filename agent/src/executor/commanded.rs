//! What the executor does about the operator's commands ([`super::orders`]): at each track
//! point it ends the mission or holds; a hold stands (or hovers) where the vehicle is until the
//! operator's resume, each second a state saying so, the delay growing by the hold. A UAV's
//! failsafe still acts while it hovers (its margin falls as the hold goes on): it leaves the
//! hold for the rendezvous, and its UGV, seeing that, leaves its own hold. An abort and the
//! UAV's part of an end are taken by the sortie check (`uav::sortie_check`) as a failsafe.

use super::orders::Orders;
use super::{at_point, AgentError, Executor, Leg, Step};
use agcvg_shared::{Mode, Phase, VehicleKind};
use std::sync::MutexGuard;

impl Executor<'_> {
    /// The operator's orders as they stand.
    pub(super) fn orders(&self) -> MutexGuard<'_, Orders> {
        self.orders.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Whether the mission ends here on the operator's command: an `end` was accepted and
    /// the vehicle can stand (a UAV on board; a UGV whose UAV has ended on board).
    pub(super) fn ending(&self) -> bool {
        if self.orders().end.is_none() {
            return false;
        }
        match self.progress.kind {
            VehicleKind::Uav => !self.body.meter.mode.airborne(),
            VehicleKind::Ugv => self
                .link
                .peer_news()
                .is_some_and(|(st, _)| matches!(st.phase, Phase::Ended { .. })),
        }
    }

    /// Before track point `i`: the mission ends here, or the vehicle holds (not in a take-off
    /// or a landing, which it finishes first). `None`: it goes on.
    pub(super) async fn orders_at_point(
        &mut self,
        leg: &mut Leg,
        i: usize,
    ) -> Result<Option<Step>, AgentError> {
        if self.ending() {
            return self.end_mission().await.map(Some);
        }
        if self.orders().held.is_none() {
            return Ok(None);
        }
        let manoeuvre = matches!(self.body.meter.mode, Mode::Takeoff | Mode::Landing);
        // A UAV on its way to land at the rendezvous lands first (it holds on board after).
        let landing = self.progress.kind == VehicleKind::Uav
            && self.body.meter.mode.airborne()
            && leg.rv.is_some_and(|(a, _)| i >= a);
        // A UGV whose UAV's failsafe flies to this rendezvous goes there, hold or not (asked
        // only of a held vehicle: no news is read otherwise).
        let uav_coming = || {
            self.progress.kind == VehicleKind::Ugv
                && leg
                    .rv
                    .is_some_and(|(_, r)| self.link.peer_failsafe(r.index as u32))
        };
        if !manoeuvre && !landing && !uav_coming() {
            return self.held(leg, i).await;
        }
        Ok(None)
    }

    /// The mission ends on the operator's command: the vehicle stands where it is, says so
    /// (`Ended`) and the agent ends.
    pub(super) async fn end_mission(&mut self) -> Result<Step, AgentError> {
        let now = self.clock.now().max(self.body.meter.last_t);
        let here = self.body.position();
        self.orders().ended = true;
        self.progress.ended = true;
        tracing::warn!(
            vehicle = self.link.me(),
            t = now,
            x = here.x,
            y = here.y,
            segment = self.progress.seq,
            "mission ended on the operator's command: standing here, the rest not executed"
        );
        self.publish(now, here, Phase::Ended { at: now }, vec![])
            .await?;
        Ok(Step::Done)
    }

    /// Holds before track point `i` until the operator's resume (or an end, or an abort),
    /// or until the UAV's failsafe must leave (then its step), or (UGV) its UAV's failsafe
    /// left: the vehicle stands (a UAV in the air hovers) and says so every pace; the delay
    /// grows by the hold. `None`: it goes on to point `i`.
    async fn held(&mut self, leg: &mut Leg, i: usize) -> Result<Option<Step>, AgentError> {
        let me = self.link.me().to_string();
        let was = self.body.meter.mode;
        let uav = self.progress.kind == VehicleKind::Uav;
        let stand = match (uav, was.airborne()) {
            (true, true) => Mode::Hover,
            (true, false) => Mode::Docked,
            (false, _) => Mode::Wait,
        };
        let here = self.body.position();
        // The delay grows by the time since the vehicle reached where it holds (not since the
        // hold began, a moment later): the leg after the hold then takes its planned time.
        // Counted from the hold's start, a UGV went on 0.25 % faster than its top speed.
        let reached = self.body.meter.last_t;
        let since = self.clock.now().max(reached);
        let delay0 = self.progress.delay;
        let index = leg.rv.map(|(_, r)| r.index as u32);
        tracing::warn!(
            vehicle = me,
            t = since,
            x = here.x,
            y = here.y,
            point = i,
            "holding on the operator's command"
        );
        self.body
            .go_to(&leg.seg, at_point(here, since, stand))
            .await?;
        let phase = Phase::Held { index, since };
        self.publish(since, here, phase, vec![]).await?;
        let every = self.link.pace().max(std::time::Duration::from_millis(100));
        // A UAV hovering while its UGV is held loses up to two seconds of margin a second (its
        // battery, and the UGV's arrival put back): it leaves the hold while a margin of two
        // checks' worth and the decision lag is left, never after it ran out.
        let guard = 4.0 * every.as_secs_f64() * self.clock.rate()
            + crate::clock::lag(self.clock.as_ref())
            + self.failsafe_reserve;
        let why = loop {
            let now = self.clock.now().max(self.body.meter.last_t);
            self.body.count_until(&leg.seg, now);
            self.progress.delay = delay0 + (now - reached).max(0.0);
            let (held, end) = {
                let o = self.orders();
                (o.held.is_some(), o.end.is_some())
            };
            if !held {
                break if end {
                    "the mission is to end"
                } else {
                    "resumed"
                };
            }
            if uav && was.airborne() {
                let mut step = self.sortie_check(leg, i).await?;
                if step.is_none() && self.progress.margin.is_some_and(|m| m < guard) {
                    self.orders().leave =
                        Some("held in the air, the battery allows no more hovering");
                    step = self.sortie_check(leg, i).await?;
                }
                if let Some(step) = step {
                    tracing::warn!(vehicle = me, held_s = now - since, margin = ?self.progress.margin, guard, "hold left: the UAV goes to its rendezvous to land on the UGV (its battery, or the operator's abort or end)");
                    return Ok(Some(step));
                }
                if self.progress.margin.is_some_and(|m| m < guard) {
                    break "the battery allows no more hovering";
                }
            } else if !uav && index.is_some_and(|k| self.link.peer_failsafe(k)) {
                tracing::warn!(
                    vehicle = me,
                    held_s = now - since,
                    "hold left: the UAV's failsafe flies to the rendezvous, which this UGV goes to"
                );
                break "the UAV's failsafe left its hold";
            }
            if now > since {
                self.publish(now, here, phase, vec![]).await?;
            }
            tokio::time::sleep(every).await;
        };
        let now = self.clock.now().max(self.body.meter.last_t);
        self.progress.delay = delay0 + (now - reached).max(0.0);
        self.body.go_to(&leg.seg, at_point(here, now, was)).await?;
        tracing::warn!(
            vehicle = me,
            t = now,
            held_s = now - since,
            delay = self.progress.delay,
            "hold over ({why}): going on, late by the hold"
        );
        self.publish(now, here, Phase::Executing, vec![]).await?;
        Ok(None)
    }
}
