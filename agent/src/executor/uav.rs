//! What only the UAV does: its failsafe (leave a sortie the battery cannot finish), land at the
//! planned point, divert to the UGV's new meeting point and ride on board from there, and (on a
//! wall clock) leave for a UGV whose agent went silent.

use super::link::PeerView;
use super::{at, at_point, decide, AgentError, Executor, Leg, PeerAt, Step};
use crate::vehicle::Approach;
use agcvg_shared::{Hold, Mode, Phase, Point, Rendezvous, TrackPoint, VehicleKind, TIME_EPS};
use std::future::Future;
use std::time::Duration;

/// Lands at the planned point at the later of both arrivals (`a` its own, `b` the UGV's);
/// returns when the landing ended.
pub(super) async fn land(
    ex: &mut Executor<'_>,
    leg: &mut Leg,
    a: f64,
    b: f64,
) -> Result<f64, AgentError> {
    let (_, r) = leg.rv.expect("a rendezvous");
    let mut meet = a.max(b);
    // On a wall clock the landing begins once the UAV knows the UGV is there: news that came
    // late (the link or the router held up) kept it hovering until now.
    if !ex.clock.is_virtual() {
        let now = ex.clock.now();
        if now > meet + crate::clock::lag(ex.clock.as_ref()) {
            tracing::warn!(
                vehicle = ex.link.me(),
                index = r.index,
                hovered_s = now - meet,
                "learnt of the UGV's arrival late: hovered at the rendezvous point until now"
            );
            meet = now;
        }
    }
    let index = r.index as u32;
    // The landing begins once the UAV is over the pad (an autopilot gets there from the
    // planned point when the UGV stands off it), and ends when the vehicle says it is down.
    let (pad, began) = if meet > a {
        ex.body.go_to(&leg.seg, at(r, a, Mode::Hover)).await?;
        ex.clock.sleep_until(meet).await;
        let pad = ex.pad(index, Point::new(r.x, r.y));
        (
            pad,
            ex.body
                .go_to(&leg.seg, at_point(pad, meet, Mode::Landing))
                .await?,
        )
    } else {
        let pad = ex.pad(index, Point::new(r.x, r.y));
        (
            pad,
            ex.body
                .go_to(&leg.seg, at_point(pad, a, Mode::Landing))
                .await?,
        )
    };
    let landed = began.max(meet) + leg.seg.landing;
    ex.clock.sleep_until(landed).await;
    let landed = ex
        .body
        .go_to(&leg.seg, at_point(pad, landed, Mode::Docked))
        .await?
        .max(landed);
    leg.met.push(Rendezvous {
        uav_arrival: a,
        ugv_arrival: b,
        landed,
        departure: r.departure + decide::late(landed, r.landed),
        ..r
    });
    Ok(landed)
}

/// The farthest (m) the UGV may report itself from the meeting point it says it stands at for
/// the UAV to land where it reports itself: an autopilot stops within its acceptance radius or
/// its own waypoint radius (ArduPilot Rover's `WP_RADIUS`, 2 m by default), GPS noise adds its
/// metres; a report further off is not of a vehicle standing there.
pub(super) const DOCK_REACH: f64 = 10.0;

impl Executor<'_> {
    /// Where the UAV lands at rendezvous `index`'s meeting point, planned at `q`: on a wall
    /// clock, where the UGV's newest state says it stands there (`AtRendezvous` or `Holding`
    /// for `index`: on an autopilot, the position the rover reported once it had stopped, off
    /// `q` by up to its acceptance radius), not where the plan says it should be; `q` when no
    /// such state came, when it reports itself beyond [`DOCK_REACH`], and in virtual time
    /// (where the UGV is where the plan puts it).
    fn pad(&self, index: u32, q: Point) -> Point {
        if self.clock.is_virtual() {
            return q;
        }
        let Some((st, _)) = self.link.peer_news() else {
            return q;
        };
        let stands = match st.phase {
            Phase::AtRendezvous { index: i, .. } | Phase::Holding { index: i, .. } => i == index,
            _ => false,
        };
        if !stands || st.completed != self.progress.seq {
            return q;
        }
        let ugv = Point::new(st.x, st.y);
        let off = ugv.dist(q);
        if !off.is_finite() || off > DOCK_REACH {
            tracing::warn!(
                vehicle = self.link.me(),
                index,
                x = st.x,
                y = st.y,
                off_m = off,
                "the UGV reports itself too far from the meeting point it stands at: landing at the planned point"
            );
            return q;
        }
        if off > 1e-6 {
            tracing::info!(
                vehicle = self.link.me(),
                index,
                x = ugv.x,
                y = ugv.y,
                off_plan_m = off,
                "landing on the UGV where it reports itself"
            );
        }
        ugv
    }

    /// The UAV's failsafe, before it goes on to track point `i` of its sortie: the margin
    /// (battery left once it has flown straight to its safe point, waited for the UGV there and
    /// landed) is computed and kept for the state; when the rest of the sortie as planned no
    /// longer fits the battery (less the failsafe reserve), the UAV leaves the sortie and flies
    /// straight there, whatever the link says. The safe point is the rendezvous point, or the
    /// UGV's new meeting point when the UGV says it holds at one. Returns the step it goes on
    /// with, or `None` to go on with the sortie.
    pub(super) async fn sortie_check(
        &mut self,
        leg: &mut Leg,
        i: usize,
    ) -> Result<Option<Step>, AgentError> {
        // Taken once, whatever this check decides: a hand-back leaves this sortie, no other.
        let handed_back = std::mem::take(&mut self.progress.leave_sortie);
        let (VehicleKind::Uav, Some((arrival, r))) = (self.progress.kind, leg.rv) else {
            return Ok(None);
        };
        if !self.body.meter.mode.airborne() {
            self.progress.margin = None;
            let mut o = self.orders();
            (o.sortie, o.leaving) = (None, false);
            return Ok(None);
        }
        let index = r.index as u32;
        // The operator's abort, or the UAV's part of an end: leave this sortie as a hand-back
        // does.
        let commanded = {
            let mut o = self.orders();
            o.sortie = Some(index);
            match (o.abort.take(), o.end, o.leave.take()) {
                (Some(_), _, _) => Some("the operator aborted it"),
                (None, Some(_), _) => Some("the operator ends the mission"),
                (None, None, why) => why,
            }
        };
        let planned_point = Point::new(r.x, r.y);
        // In virtual time the plan alone decides (deterministic runs); news are wall-clock.
        let news = (!self.clock.is_virtual())
            .then(|| self.link.peer_news())
            .flatten()
            .filter(|(st, _)| st.completed == self.progress.seq);
        // A UGV silent for a while may be down: then it stands where it last reported.
        let silent = match &news {
            Some((_, age)) => *age > self.link.pace(),
            None => true,
        };
        let down = !self.clock.is_virtual() && silent && self.link.peer_down().await;
        let news = news.map(|(st, _)| st);
        let (point, ugv_eta, hold) = match news.as_ref().map(|st| st.phase) {
            _ if down && news.is_some() => {
                let st = news.as_ref().expect("news");
                let ugv = self.link.peer_segment(&leg.seg).await?;
                let (point, q, since) = decide::where_silent_ugv_stands(st);
                let planned = ugv.track.get(point as usize).map_or(since, |p| p.t);
                let h = Hold {
                    x: q.x,
                    y: q.y,
                    point,
                    planned,
                    since,
                    leave: since,
                    ready: None,
                };
                (q, since, Some(h))
            }
            Some(Phase::Holding { index: k, hold }) if k == index => {
                (Point::new(hold.x, hold.y), hold.since, Some(hold))
            }
            Some(Phase::AtRendezvous { index: k, arrival }) if k == index => {
                (planned_point, arrival, None)
            }
            _ => {
                let delay = news.as_ref().map_or(leg.d0, |st| st.delay.max(leg.d0));
                (planned_point, r.ugv_arrival + delay, None)
            }
        };
        let seg = &leg.seg;
        let now = self.body.meter.last_t;
        let sortie = decide::Sortie {
            here: self.body.position(),
            now,
            battery: self.body.battery(),
            point,
            planned_arrival: seg.track[arrival].t
                + self.progress.delay
                + planned_point.dist(point) / seg.uav_speed,
            ugv_eta,
        };
        let m = decide::margins(&sortie, seg, self.body.landing(seg.landing));
        self.progress.margin = Some(m.margin);
        let nothing_left = i >= arrival && hold.is_none();
        if nothing_left {
            if let Some(what) = commanded {
                tracing::warn!(
                    vehicle = self.link.me(),
                    index,
                    "{what}: already on the way to the rendezvous point"
                );
            }
            return Ok(None);
        }
        let lost = self.link_lost();
        if !lost
            && !handed_back
            && commanded.is_none()
            && !decide::must_leave_sortie(&m, self.failsafe_reserve)
        {
            return Ok(None);
        }
        self.orders().leaving = true;
        let me = self.link.me();
        let left_at = self.progress.point.unwrap_or(0);
        tracing::warn!(
            vehicle = me,
            index,
            point = left_at,
            battery = sortie.battery,
            battery_from = if sortie.battery < self.body.meter.battery {
                "autopilot"
            } else {
                "model"
            },
            margin = m.margin,
            slack = m.slack,
            x = point.x,
            y = point.y,
            "failsafe: {}: leaving it, flying straight to the UGV",
            if let Some(what) = commanded {
                what
            } else if handed_back {
                "its autopilot took it over"
            } else if lost {
                "the link is lost"
            } else {
                "the rest of the sortie does not fit the battery"
            }
        );
        if m.margin < -TIME_EPS {
            tracing::error!(
                vehicle = me,
                index,
                margin = m.margin,
                "failsafe too late: even the straight flight to the UGV lands beyond the battery"
            );
        }
        self.progress.failsafe = Some(index);
        self.progress.failsafe_point = left_at;
        self.progress.failsafe_pack = self.body.measured_pack();
        if let Some(pack) = self.progress.failsafe_pack {
            tracing::warn!(
                vehicle = me,
                index,
                pack_s = pack,
                model_s = leg.seg.battery,
                "the autopilot's pack holds less than the model's: the ground station is to plan the rest with it"
            );
        }
        let here = sortie.here;
        let phase = Phase::Failsafe {
            index,
            point: left_at,
            pack: self.progress.failsafe_pack,
        };
        let turn = at_point(here, sortie.now, Mode::Fly);
        self.body.go_to(&leg.seg, turn).await?;
        self.publish(sortie.now, here, phase, vec![]).await?;
        if let Some(h) = hold {
            if down {
                // Chosen by the UAV: a restarting UGV learns it from the book.
                self.book.lock().expect("book").holds.insert(index, h);
            }
            return Ok(Some(Step::Divert {
                arrival: sortie.now,
                hold: h,
            }));
        }
        let there = at(r, m.arrive, Mode::Hover);
        self.body
            .head_for(there, Some(leg.seg.uav_speed), Approach::Near)
            .await?;
        self.clock.sleep_until(m.arrive).await;
        self.body.go_to(&leg.seg, there).await?;
        self.book.lock().expect("book").pos = planned_point;
        Ok(Some(Step::Meet { arrival: m.arrive }))
    }

    /// The UGV cannot make it in time: fly to where it holds, land there, ride on board to the
    /// planned point.
    pub(super) async fn divert(
        &mut self,
        leg: &mut Leg,
        a: f64,
        h: Hold,
    ) -> Result<Step, AgentError> {
        let (_, r) = leg.rv.expect("a rendezvous");
        let index = r.index as u32;
        // At the planned point, or wherever its failsafe left the sortie.
        let here = self.body.position();
        // Gone from the planned point: a UGV asking there must not take it for arrived.
        self.book.lock().expect("book").arrivals.remove(&index);
        // Say where the UAV is going (a restarting UGV must not drive off).
        self.publish(a, here, Phase::Holding { index, hold: h }, vec![])
            .await?;
        let leave =
            decide::leave_for_hold(a, &h, (!self.clock.is_virtual()).then(|| self.clock.now()));
        tracing::warn!(
            vehicle = self.link.me(),
            index,
            x = h.x,
            y = h.y,
            leave,
            "the UGV is late: flying to its new meeting point"
        );
        let first = if leave > a { Mode::Hover } else { Mode::Fly };
        let from = |t: f64, mode: Mode| at_point(here, t, mode);
        self.body.go_to(&leg.seg, from(a, first)).await?;
        if leave > a {
            self.clock.sleep_until(leave).await;
            self.body.go_to(&leg.seg, from(leave, Mode::Fly)).await?;
        }
        let q = Point::new(h.x, h.y);
        let arrive = leave + here.dist(q) / leg.seg.uav_speed;
        let down = self.land_at_hold(leg, index, q, arrive, h.since).await?;
        let landed = self.ride(leg, index, &h, down).await?;
        leg.met.push(Rendezvous {
            x: q.x,
            y: q.y,
            uav_arrival: arrive,
            ugv_arrival: h.since,
            landed: down,
            departure: r.departure + decide::late(landed, r.landed),
            ..r
        });
        Ok(Step::EndSegment {
            landed: Some(landed),
        })
    }

    /// Reaches the meeting point `q` at `arrive`, lands once the UGV stands there (`since`),
    /// and says so (`Diverted`). Returns when the landing ended.
    async fn land_at_hold(
        &mut self,
        leg: &Leg,
        index: u32,
        q: Point,
        arrive: f64,
        since: f64,
    ) -> Result<f64, AgentError> {
        let pt = |t: f64, mode: Mode| at_point(q, t, mode);
        let land_from = arrive.max(since);
        let first = if land_from > arrive {
            Mode::Hover
        } else {
            Mode::Landing
        };
        self.body
            .head_for(pt(arrive, first), Some(leg.seg.uav_speed), Approach::Near)
            .await?;
        self.clock.sleep_until(arrive).await;
        let (pad, began) = if land_from > arrive {
            self.body.go_to(&leg.seg, pt(arrive, first)).await?;
            self.clock.sleep_until(land_from).await;
            let pad = self.pad(index, q);
            let began = self
                .body
                .go_to(&leg.seg, at_point(pad, land_from, Mode::Landing))
                .await?;
            (pad, began)
        } else {
            let pad = self.pad(index, q);
            (
                pad,
                self.body
                    .go_to(&leg.seg, at_point(pad, arrive, first))
                    .await?,
            )
        };
        let down = began.max(land_from) + leg.seg.landing;
        self.clock.sleep_until(down).await;
        let down = self
            .body
            .go_to(&leg.seg, at_point(pad, down, Mode::Docked))
            .await?
            .max(down);
        if self.body.meter.battery < -TIME_EPS {
            tracing::error!(
                vehicle = self.link.me(),
                index,
                battery = self.body.meter.battery,
                "battery ran out reaching the new meeting point"
            );
        }
        self.book.lock().expect("book").landed.insert(index, down);
        let phase = Phase::Diverted {
            index,
            landed: down,
        };
        self.publish(down, q, phase, vec![]).await?;
        Ok(down)
    }

    /// On board, the UAV goes where the UGV goes: the UGV's planned track from the hold to the
    /// rendezvous point, late by what the hold took. Returns when the UGV reaches the point (or
    /// the landing, if later): the rendezvous's end.
    async fn ride(
        &mut self,
        leg: &Leg,
        index: u32,
        h: &Hold,
        down: f64,
    ) -> Result<f64, AgentError> {
        let (_, r) = leg.rv.expect("a rendezvous");
        let ugv_seg = self.link.peer_segment(&leg.seg).await?;
        let ugv_arrival = decide::arrival_index(&ugv_seg, &r, agcvg_shared::VehicleKind::Ugv);
        let check = super::sanity::PeerCheck::of(&leg.seg, Some(&ugv_seg.track));
        let me = self.link.me();
        let fits = |t: f64| {
            let verdict = check.as_ref().map(|c| c.time("resumed", t, h.planned));
            super::sanity::kept(me, "resumed", t, verdict)
        };
        let (go, _) = self
            .link
            .ask_peer(index, self.patience, |ev| match ev {
                PeerView::Reply(r) => r.resumed.and_then(fits),
                PeerView::State(Phase::Resumed { index: i, at }) if *i == index => fits(*at),
                // Past the hold point in this segment: it resumed, late by the delay it
                // carries since (the state that said when is gone from the ground station's
                // copy).
                PeerView::Progress(st)
                    if st.completed == index && st.point.is_some_and(|k| k > h.point) =>
                {
                    fits(h.planned + st.delay)
                }
                PeerView::State(_) | PeerView::Progress(_) => None,
            })
            .await?;
        let late = go - h.planned;
        let q = TrackPoint {
            t: go,
            x: h.x,
            y: h.y,
            mode: Mode::Docked,
        };
        if go > down {
            self.clock.sleep_until(go).await;
            self.body.go_to(&leg.seg, q).await?;
        }
        let on_board = ugv_seg
            .track
            .iter()
            .take(ugv_arrival + 1)
            .skip(h.point as usize + 1);
        for p in on_board {
            let t = p.t + late;
            self.clock.sleep_until(t).await;
            let p = TrackPoint {
                t,
                mode: Mode::Docked,
                ..*p
            };
            self.body.go_to(&leg.seg, p).await?;
        }
        let b = ugv_seg.track[ugv_arrival].t + late;
        Ok(b.max(down))
    }
}

impl Executor<'_> {
    /// Before the take-off at track point `i` that ends a ride on board (wall clock only): the
    /// UAV takes off where the UGV carried it, so it waits until the UGV reports it reached its
    /// own planned point at the take-off's planned time (from the UGV's planned segment), and
    /// takes the UGV's delay (a UGV held up under it makes the take-off late by as much).
    /// Without the UGV's planned segment, or without news within the patience, it takes off as
    /// planned, saying so.
    pub(super) async fn await_carrier(&mut self, leg: &Leg, i: usize) -> Result<(), AgentError> {
        if self.progress.kind != VehicleKind::Uav || self.clock.is_virtual() || i == 0 {
            return Ok(());
        }
        let (p, prev) = (leg.seg.track[i], leg.seg.track[i - 1]);
        if p.mode != Mode::Takeoff || prev.mode != Mode::Docked {
            return Ok(());
        }
        let seq = self.progress.seq;
        let me = self.link.me().to_string();
        self.on_board_while_link_lost().await;
        let ugv = self.link.peer_segment(&leg.seg).await;
        let Ok(ugv) = ugv else {
            tracing::warn!(
                vehicle = me,
                "the UGV's planned segment is out of reach: taking off as planned"
            );
            return Ok(());
        };
        // The UGV's point at the take-off: its last planned point at or before it.
        let at = ugv
            .track
            .partition_point(|g| g.t <= p.t + TIME_EPS)
            .saturating_sub(1) as u32;
        let at_t = ugv.track.get(at as usize).map_or(p.t, |g| g.t);
        let w = super::PeerWait {
            waiting: "on board: waiting for the UGV to reach the take-off point",
            late: "the UGV carried the UAV to its take-off point late: taking off late",
            gave_up: "no news of the UGV at the take-off point: taking off as planned",
            again: None,
        };
        // Reached: a later segment, a later point, or (a state between points: a wait, a
        // hold) a planned moment at or past that point's.
        self.await_peer(w, i, p.t, |st| {
            let reached = st.completed > seq
                || (st.completed == seq
                    && (st.point.is_some_and(|k| k >= at) || st.t - st.delay >= at_t - TIME_EPS));
            reached.then_some(Some(st.delay))
        })
        .await;
        Ok(())
    }
}

impl Executor<'_> {
    /// On board before a take-off with its links lost (neither the UGV nor the planner service
    /// reachable): the UAV cannot learn where the UGV carried it, nor reach anyone once up, so it
    /// stays on board (charging) until a link is back, at most the patience (60 s without one),
    /// said once.
    async fn on_board_while_link_lost(&mut self) {
        if !self.link_lost() {
            return;
        }
        let limit = self.patience.unwrap_or(Duration::from_secs(60));
        tracing::warn!(
            vehicle = self.link.me(),
            patience_s = limit.as_secs_f64(),
            "link lost on board: staying on board until the UGV or the ground station is heard again"
        );
        let start = tokio::time::Instant::now();
        while self.link.link_lost().is_some() && start.elapsed() < limit {
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    }
}

/// What a UAV waiting at the planned point reads while it watches its UGV.
pub(super) struct Watch<'a, 's> {
    pub link: &'a super::link::Link<'s>,
    pub clock: &'a dyn crate::clock::Clock,
    pub book: &'a std::sync::Mutex<super::book::Book>,
    /// Segments completed.
    pub seq: u32,
    /// Battery at the arrival at the planned point.
    pub battery: f64,
    /// The delay both vehicles carry into this rendezvous.
    pub delay: f64,
    /// See [`super::AgentConfig::link_loss_timeout`].
    pub link_loss_timeout: Duration,
}

/// Waits for `asked` (the UGV's answer at the planned point) while checking, every 20 ms, whether
/// the UGV's agent is down and the battery down to the flight to where the UGV stands: then the
/// UAV makes that point its new meeting point (and says so in its book) instead of waiting.
pub(super) async fn ask_or_divert(
    w: Watch<'_, '_>,
    leg: &Leg,
    asked: impl Future<Output = Result<(PeerAt, bool), AgentError>>,
    index: u32,
    a: f64,
) -> Result<(PeerAt, bool), AgentError> {
    tokio::pin!(asked);
    let mut last_check = w.clock.now();
    loop {
        tokio::select! {
            r = &mut asked => return r,
            _ = tokio::time::sleep(Duration::from_millis(20)) => {
                let now = w.clock.now();
                // Mission time between checks: the decision must come before it is too late
                // by up to two of them.
                let step = now - last_check;
                last_check = now;
                let left = w.battery - (now - a) - 2.0 * step;
                if let Some(b) = blind_landing(&w, leg, index) {
                    return Ok((PeerAt::Arrived(b), false));
                }
                if let Some(h) = stranded(&w, leg, left, now).await {
                    tracing::warn!(vehicle = w.link.me(), index, x = h.x, y = h.y, battery = left, "the UGV's agent is down: flying to where the UGV stands");
                    w.book.lock().expect("book").holds.insert(index, h);
                    return Ok((PeerAt::Hold(h), true));
                }
            }
        }
    }
}

/// The UAV's link-loss action at the planned point: with neither the UGV nor the planner service
/// reachable for the link-loss timeout, the UGV is where the UAV can find it, at the planned
/// point (its own link-loss action holds it there with the pad free; with its own links up it
/// waits there for a UAV it cannot hear): the UAV lands on it now, or at the UGV's expected
/// arrival (its planned one plus the delay both carry) if that is later. `None` while a link is
/// up.
fn blind_landing(w: &Watch<'_, '_>, leg: &Leg, index: u32) -> Option<f64> {
    let lost = w.link.link_lost().filter(|d| *d >= w.link_loss_timeout)?;
    let (_, r) = leg.rv?;
    // It hovered here meanwhile: it lands now, or at the UGV's expected arrival if later.
    let b = (r.ugv_arrival + w.delay).max(w.clock.now());
    tracing::warn!(
        vehicle = w.link.me(),
        index,
        lost_s = lost.as_secs_f64(),
        ugv_expected = r.ugv_arrival + w.delay,
        landing_at = b,
        "link lost at the rendezvous point: neither the peer nor the ground station reachable; landing on the UGV here (it holds here)"
    );
    Some(b)
}

/// A new meeting point the UAV chooses itself, or `None` while it can still wait: when the
/// UGV's agent is down (no liveliness token, while the planner service's is up: with both gone
/// the UAV may be the one cut off), or up again but silent since (an agent started again is up
/// before it has resumed and decided anything), its vehicle stands where it last reported, and
/// once `battery` is down to the flight there plus the landing (plus a margin), the UAV goes.
async fn stranded(w: &Watch<'_, '_>, leg: &Leg, battery: f64, now: f64) -> Option<Hold> {
    let back_but_silent = w.link.reaches("planner") && w.link.peer_back_but_silent();
    if !back_but_silent && !w.link.peer_down().await {
        return None;
    }
    // The newest state known of it, the store's copy asked for at most a pace (a query that
    // waited for its timeout here held the UAV in the air for it).
    if back_but_silent {
        let _ = w.link.news_from_store().await;
    }
    let (st, _) = w.link.peer_news()?;
    if st.completed != w.seq {
        return None;
    }
    let (_, r) = leg.rv?;
    let (point, q, since) = decide::where_silent_ugv_stands(&st);
    let lag = crate::clock::lag(w.clock);
    if !decide::must_fly_to_ugv(Point::new(r.x, r.y), q, battery, &leg.seg, lag) {
        return None;
    }
    // Only once it goes: this asks the store, and the wait checks every 20 ms.
    let ugv = w.link.peer_segment(&leg.seg).await.ok()?;
    Some(Hold {
        x: q.x,
        y: q.y,
        point,
        planned: ugv.track.get(point as usize)?.t,
        since,
        leave: now,
        ready: None,
    })
}
