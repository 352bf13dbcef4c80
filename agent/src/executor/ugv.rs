//! What only the UGV does: hold at a new meeting point until its UAV is on board, and hold at
//! the planned point through the UAV's landing.

use super::link::PeerView;
use super::{at, AgentError, Executor, Leg, Step};
use agcvg_shared::{Hold, Mode, Phase, TrackPoint};

impl Executor<'_> {
    /// Too late for the UAV's battery: stand at track point `i` (free to go on at `ready`) and
    /// let the UAV come; go on once it landed on board, late by what the hold took.
    pub(super) async fn hold(
        &mut self,
        leg: &mut Leg,
        i: usize,
        h: Hold,
        ready: f64,
    ) -> Result<Step, AgentError> {
        let (_, r) = leg.rv.expect("a rendezvous to hold for");
        let index = r.index as u32;
        // The track point held at (the times below are the hold's own).
        let p = leg.seg.track[i];
        tracing::warn!(
            vehicle = self.link.me(),
            index,
            x = h.x,
            y = h.y,
            since = h.since,
            "late for the rendezvous: holding at a new meeting point"
        );
        self.book.lock().expect("book").holds.insert(index, h);
        let wait = TrackPoint {
            mode: Mode::Wait,
            t: ready,
            ..p
        };
        self.body.go_to(&leg.seg, wait).await?;
        self.publish(ready, p.pos(), Phase::Holding { index, hold: h }, vec![])
            .await?;
        let check = super::sanity::PeerCheck::of(&leg.seg, None);
        let me = self.link.me();
        let fits = |l: f64| {
            let verdict = check.as_ref().map(|c| c.time("landed", l, h.planned));
            super::sanity::kept(me, "landed", l, verdict)
        };
        let (landed, _) = self
            .link
            .ask_peer(index, self.patience, |ev| match ev {
                PeerView::Reply(r) => r.landed.and_then(fits),
                PeerView::State(Phase::Diverted { index: i, landed }) if *i == index => {
                    fits(*landed)
                }
                // Docked in this segment after the hold began (or further on): it landed on
                // board, at the latest when that state was sent (the state that said when is
                // gone from the ground station's copy).
                PeerView::Progress(st)
                    if st.completed > index
                        || (st.completed == index
                            && st.mode == Mode::Docked
                            && st.t >= h.since) =>
                {
                    fits(st.t)
                }
                PeerView::State(_) | PeerView::Progress(_) => None,
            })
            .await?;
        // The UAV is on board: go on from here (once free to), late by what the hold took.
        let now = if self.clock.is_virtual() {
            f64::NEG_INFINITY
        } else {
            self.clock.now()
        };
        let go = landed.max(ready).max(now);
        self.clock.sleep_until(go).await;
        self.body.go_to(&leg.seg, TrackPoint { t: go, ..p }).await?;
        self.progress.delay = go - p.t;
        leg.held = Some((h, landed));
        self.book.lock().expect("book").resumed.insert(index, go);
        self.publish(go, p.pos(), Phase::Resumed { index, at: go }, vec![])
            .await?;
        tracing::info!(
            vehicle = self.link.me(),
            index,
            landed,
            "UAV landed at the new meeting point; going on"
        );
        Ok(Step::Drive { from: i + 1 })
    }
}

impl Executor<'_> {
    /// Before the UGV drives on to track point `i` from the point its UAV takes off at (wall
    /// clock only): while the UAV's last report says it is on board before this segment's
    /// take-off ([`super::decide::on_board_before_take_off`]), the UGV
    /// stays, pad under the UAV, until the UAV reports it is airborne (or further on), and
    /// takes the UAV's delay if larger, for the sortie's too (a UAV whose agent was down across
    /// its take-off lifts off late, and the UGV must not drive away under it). With no news of
    /// the UAV at all (this agent just started again, neither the UAV nor the store heard yet)
    /// it waits for some, as the plan has the UAV on board; without news within the patience,
    /// it goes on as planned, saying so.
    pub(super) async fn await_lift_off(
        &mut self,
        leg: &mut Leg,
        i: usize,
    ) -> Result<(), AgentError> {
        if self.progress.kind != agcvg_shared::VehicleKind::Ugv || self.clock.is_virtual() || i == 0
        {
            return Ok(());
        }
        let Some(ts) = leg.seg.sortie_start else {
            return Ok(());
        };
        let eps = agcvg_shared::TIME_EPS;
        let (prev, p) = (leg.seg.track[i - 1], leg.seg.track[i]);
        if !(prev.t <= ts + eps && p.t > ts + eps) {
            return Ok(());
        }
        // A hold decided at the restart: the UAV is past its take-off, coming to this UGV or
        // already on board after it came (it waits for this UGV to go on, not the other way).
        if leg.forced.is_some() {
            return Ok(());
        }
        let seq = self.progress.seq;
        let index = leg.rv.map(|(_, r)| r.index as u32);
        let w = super::PeerWait {
            waiting: "waiting for the UAV on board to lift off before driving on",
            late: "the UAV lifted off late: going on late",
            gave_up: "no news of the UAV's take-off: going on as planned",
            again: None,
        };
        // A UAV known to be on board before this take-off holds the UGV (news of it docked
        // from an earlier segment counts: it has not lifted off in this one), and so does no
        // news of it at all; news of it airborne or further on lets the UGV go on (late, if it
        // lifted off late).
        let mut lifted_with = None;
        self.await_peer(w, i, p.t, |st| {
            let on_board = super::decide::on_board_before_take_off(st, seq, index);
            let lifted = (st.completed == seq && st.mode.airborne()).then_some(st.delay);
            lifted_with = lifted;
            (!on_board).then_some(lifted_with)
        })
        .await;
        // The sortie starts with the delay the UAV lifted off with: a UGV that kept its own
        // (smaller) one took the UAV's battery to end that much earlier, and held for it at a
        // new meeting point though both were on time for the plan (a late start, 0.66 s apart).
        // The UAV's own, not this UGV's: a UGV restarted at the take-off point carries its
        // downtime, which is no part of a sortie that began before it (it took the UAV's
        // battery to end 13 s later than it did: chaos seed 77777 run 99). A UAV lifts off no
        // earlier than its UGV brings it, so otherwise the UAV's is the larger.
        if let Some(d) = lifted_with {
            leg.d0 = d;
        }
        Ok(())
    }
}

/// Both at the planned point: hold through the UAV's landing at the later arrival (`a` its
/// own, `b` the UAV's). On a wall clock the UGV then stays until the UAV reports the landing
/// done (its state of the next segment), and takes the UAV's landing when it ended later (a
/// UAV that learnt of this UGV's arrival late began it late); with no news of the UAV at all
/// it waits for some, and without news within the patience it goes on, saying so. Returns
/// when the landing ended.
pub(super) async fn wait_for_landing(
    ex: &mut Executor<'_>,
    leg: &mut Leg,
    a: f64,
    b: f64,
) -> Result<f64, AgentError> {
    let (i, r) = leg.rv.expect("a rendezvous");
    let mut landed = a.max(b) + leg.seg.landing;
    ex.body.go_to(&leg.seg, at(r, a, Mode::Wait)).await?;
    ex.clock.sleep_until(landed).await;
    if !ex.clock.is_virtual() {
        let seq = ex.progress.seq;
        let mut reported = None;
        let w = super::PeerWait {
            waiting: "waiting for the UAV to report its landing on board before driving on",
            late: "the UAV's landing ended late",
            gave_up: "no news of the UAV's landing: going on as planned",
            again: None,
        };
        ex.await_peer(w, i, landed - ex.progress.delay, |st| {
            (st.completed > seq).then(|| {
                reported = Some(r.landed + st.delay);
                None
            })
        })
        .await;
        if let Some(l) = reported.filter(|l| *l > landed + agcvg_shared::TIME_EPS) {
            tracing::warn!(
                vehicle = ex.link.me(),
                index = r.index,
                later_s = l - landed,
                "the UAV's landing ended later than both arrivals imply: held until it was down"
            );
            landed = l;
        }
        // The report's own lag (a state through the router, within the decision lag) is not
        // added: the UGV goes on from the landing the UAV reports.
    }
    ex.body.go_to(&leg.seg, at(r, landed, Mode::Wait)).await?;
    Ok(landed)
}
