//! At the rendezvous point: the arrival recorded and published, the outcome learnt from the
//! peer, the landing (or the UAV's landing on board elsewhere), and the segment's end.

use super::link::PeerView;
use super::sanity::{self, PeerCheck};
use super::{at, decide, uav, ugv, AgentError, Executor, Leg, PeerAt, Step};
use agcvg_shared::{Hold, Mode, Phase, Point, VehicleKind};

impl Executor<'_> {
    /// At the rendezvous point since `arrival`: records and publishes the arrival, then learns
    /// from the peer how the rendezvous turns out.
    pub(super) async fn meet(&mut self, leg: &mut Leg, arrival: f64) -> Result<Step, AgentError> {
        let (arrival_idx, r) = leg.rv.expect("a rendezvous to meet at");
        let index = r.index as u32;
        self.book
            .lock()
            .expect("book")
            .arrivals
            .insert(index, arrival);
        self.progress.point = Some(arrival_idx as u32);
        let here = Point::new(r.x, r.y);
        self.publish(
            arrival,
            here,
            Phase::AtRendezvous { index, arrival },
            vec![],
        )
        .await?;
        let event = match leg.held {
            // The UAV already landed on board at the new meeting point.
            Some((_, landed)) => PeerAt::Aboard(landed),
            None => self.learn_outcome(leg, index, arrival).await?,
        };
        match (self.progress.kind, event) {
            (_, PeerAt::Arrived(peer)) => Ok(Step::Land { arrival, peer }),
            (VehicleKind::Uav, PeerAt::Hold(hold)) => Ok(Step::Divert { arrival, hold }),
            (VehicleKind::Ugv, PeerAt::Aboard(landed)) => Ok(Step::Aboard { arrival, landed }),
            (_, ev) => {
                tracing::error!(
                    vehicle = self.link.me(),
                    index,
                    ?ev,
                    "unexpected rendezvous outcome"
                );
                Err(AgentError::Protocol(format!(
                    "rendezvous {index}: unexpected outcome {ev:?}"
                )))
            }
        }
    }

    /// Asks the peer until it says it arrived (or, to a UAV, that it holds elsewhere). On a
    /// wall clock a UAV whose UGV's agent is down does not wait for ever (see `uav::stranded`).
    pub(super) async fn learn_outcome(
        &mut self,
        leg: &Leg,
        index: u32,
        arrival: f64,
    ) -> Result<PeerAt, AgentError> {
        let want_hold = self.progress.kind == VehicleKind::Uav;
        // A UAV checks a new meeting point against its UGV's planned segment. On a wall clock
        // only a copy at hand (fetched while the segment began): a query to a ground station
        // that is going away would wait for its timeout, the UAV hovering meanwhile.
        let peer_seg = if !want_hold {
            None
        } else if self.clock.is_virtual() {
            self.link.peer_segment(&leg.seg).await.ok()
        } else {
            self.link.peer_segment_at_hand(&leg.seg)
        };
        let check = PeerCheck::of(&leg.seg, peer_seg.as_ref().map(|s| s.track.as_slice()))
            .map(|c| c.on_clock(self.clock.as_ref()));
        let me = self.link.me();
        let arrived = |b: f64| {
            let verdict = check.as_ref().map(|c| c.arrival(b));
            sanity::kept(me, "arrival", PeerAt::Arrived(b), verdict)
        };
        let held = |h: &Hold| {
            let verdict = check.as_ref().map(|c| c.hold(h));
            sanity::kept(me, "hold", PeerAt::Hold(*h), verdict)
        };
        let asked = self.link.ask_peer(index, self.patience, |ev| match ev {
            PeerView::Reply(r) => match (r.arrived, r.hold) {
                (Some(b), _) => arrived(b),
                (None, Some(h)) if want_hold => held(&h),
                _ => None,
            },
            PeerView::State(Phase::AtRendezvous { index: i, arrival }) if *i == index => {
                arrived(*arrival)
            }
            PeerView::State(Phase::Holding { index: i, hold }) if *i == index && want_hold => {
                held(hold)
            }
            // A UAV past this rendezvous (its arrival's state gone from the ground station's
            // copy by the time it was asked) arrived: no later than this UGV as far as the
            // landing goes, whose end the UAV's report gives (`ugv::wait_for_landing`).
            PeerView::Progress(st) if !want_hold && st.completed > index => {
                Some(PeerAt::Arrived(arrival))
            }
            PeerView::State(_) | PeerView::Progress(_) => None,
        });
        let watch = want_hold && !self.clock.is_virtual();
        let (ev, _) = if watch {
            let w = uav::Watch {
                link: &self.link,
                clock: self.clock.as_ref(),
                book: &self.book,
                seq: self.progress.seq,
                battery: self.body.battery(),
                delay: self.progress.delay,
                link_loss_timeout: self.link_loss_timeout,
            };
            uav::ask_or_divert(w, leg, asked, index, arrival).await?
        } else {
            asked.await?
        };
        // No clock is set here: both count from the mission's start (a peer's arrival later
        // than this clock's now is its machine's clock offset, which the landing's
        // `sleep_until` waits out).
        Ok(ev)
    }

    /// Both at the planned point: the UAV lands at the later arrival; the UGV holds through
    /// the landing.
    pub(super) async fn land(&mut self, leg: &mut Leg, a: f64, b: f64) -> Result<Step, AgentError> {
        let landed = match self.progress.kind {
            VehicleKind::Uav => uav::land(self, leg, a, b).await?,
            VehicleKind::Ugv => ugv::wait_for_landing(self, leg, a, b).await?,
        };
        Ok(Step::EndSegment {
            landed: Some(landed),
        })
    }

    /// The UGV whose UAV landed on board at its new meeting point is done at the planned point.
    pub(super) async fn aboard(
        &mut self,
        leg: &mut Leg,
        a: f64,
        down: f64,
    ) -> Result<Step, AgentError> {
        let (_, r) = leg.rv.expect("a rendezvous");
        self.body.go_to(&leg.seg, at(r, a, Mode::Wait)).await?;
        Ok(Step::EndSegment {
            landed: Some(a.max(down)),
        })
    }

    /// After rendezvous `index`, whose sortie the UAV's failsafe left (this UAV's own, or the
    /// peer's as its state said): waits up to [`super::REVISION_WAIT`] for the ground station's
    /// plan of the rest of the mission (the next segment in a higher revision), both vehicles
    /// standing at the point meanwhile (the UAV charging on board). Without one, the old plan
    /// goes on and what the sortie left is said to be left.
    async fn await_revision(&mut self, leg: &Leg, index: u32) -> Result<(), AgentError> {
        let abandoned = match self.progress.kind {
            VehicleKind::Uav => self.progress.failsafe == Some(index),
            VehicleKind::Ugv => self.link.peer_failsafe(index),
        };
        if self.progress.seq >= self.progress.total {
            return Ok(());
        }
        let me = self.link.me().to_string();
        // A new plan already in counts too (this agent was down when the failsafe acted).
        let wait = if abandoned {
            tracing::info!(
                vehicle = me,
                index,
                "the failsafe left sortie {index}: waiting for the ground station's plan of the rest"
            );
            super::REVISION_WAIT
        } else {
            std::time::Duration::ZERO
        };
        if abandoned && self.progress.kind == VehicleKind::Uav {
            self.say_failsafe_again(index).await?;
        }
        match self
            .link
            .revised_segment(self.progress.seq, leg.seg.revision, wait)
            .await?
        {
            Some(s) => {
                tracing::info!(
                    vehicle = me,
                    revision = s.revision,
                    segments = s.total,
                    "the rest of the mission was planned again: going on with the new plan"
                );
                if !self.clock.is_virtual() {
                    self.start_revision(index + 1, s.track[0].t).await?;
                }
            }
            None if !abandoned => {}
            None => {
                tracing::warn!(
                    vehicle = me,
                    index,
                    waited_s = wait.as_secs(),
                    "no new plan came: going on with the old one; what the failsafe left of sortie {index} stays uncovered"
                );
                // It stood at the point all the wait: the old plan goes on from now, not from
                // its planned departure (before, the UAV's next sortie was recorded from its
                // planned take-off while it waited on board, and ran over the battery:
                // station/tests/multihost.rs at scaled:2).
                if let Some((_, r)) = leg.rv {
                    let stood = self.clock.now() - r.departure;
                    self.progress.delay = self.progress.delay.max(stood);
                }
            }
        }
        Ok(())
    }

    /// The UAV says again that its failsafe left the sortie of rendezvous `index`, once the
    /// ground station is in reach (waiting up to half of [`super::REVISION_WAIT`] for it): the
    /// first `Failsafe` state may have gone nowhere (a failsafe for a lost link), and the
    /// service plans the rest only on a state it hears live (it asks once per rendezvous).
    async fn say_failsafe_again(&mut self, index: u32) -> Result<(), AgentError> {
        if self.clock.is_virtual() {
            return Ok(());
        }
        let until = tokio::time::Instant::now() + super::REVISION_WAIT / 2;
        while !self.link.reaches("planner") {
            if tokio::time::Instant::now() >= until {
                return Ok(());
            }
            tokio::time::sleep(std::time::Duration::from_millis(50)).await;
        }
        let phase = Phase::Failsafe {
            index,
            point: self.progress.failsafe_point,
            pack: self.progress.failsafe_pack,
        };
        let pos = self.body.position();
        self.publish(self.clock.now(), pos, phase, vec![]).await
    }

    /// On a wall clock the new plan's first point (planned at `first`) may have passed while
    /// both waited for it: both start it late by the same delay, the UGV's (the UAV is on board
    /// and goes where the UGV goes). The UGV says when it goes on toward rendezvous `next`
    /// (`Resumed`); the UAV takes that.
    async fn start_revision(&mut self, next: u32, first: f64) -> Result<(), AgentError> {
        let go = match self.progress.kind {
            VehicleKind::Ugv => {
                let now = self.clock.now();
                self.book.lock().expect("book").resumed.insert(next, now);
                let pos = self.body.position();
                let phase = Phase::Resumed {
                    index: next,
                    at: now,
                };
                self.progress.delay = self.progress.delay.max(now - first);
                self.publish(now, pos, phase, vec![]).await?;
                return Ok(());
            }
            VehicleKind::Uav => {
                let (go, _) = self
                    .link
                    .ask_peer(next, self.patience, |ev| match ev {
                        PeerView::Reply(r) => r.resumed,
                        PeerView::State(Phase::Resumed { index, at }) if *index == next => {
                            Some(*at)
                        }
                        PeerView::State(_) | PeerView::Progress(_) => None,
                    })
                    .await?;
                go
            }
        };
        self.progress.delay = self.progress.delay.max(go - first);
        self.clock.sleep_until(go).await;
        Ok(())
    }

    /// The segment is done: the delay carried on is the landing's, the state says so.
    pub(super) async fn end_segment(
        &mut self,
        leg: &mut Leg,
        landed: Option<f64>,
    ) -> Result<Step, AgentError> {
        if let (Some(landed), Some((_, r))) = (landed, leg.rv) {
            self.progress.delay = decide::late(landed, r.landed);
            tracing::debug!(
                vehicle = self.link.me(),
                index = r.index,
                landed,
                "rendezvous done"
            );
        }
        let ending = {
            let mut o = self.orders();
            (o.sortie, o.leaving) = (None, false);
            o.end.is_some()
        };
        let p = &mut self.progress;
        p.seq += 1;
        p.point = None;
        p.waiting_at = None;
        p.done += 1;
        if ending && p.seq < p.total {
            // The operator's end: the UAV is on board after this rendezvous's landing.
            let met = std::mem::take(&mut leg.met);
            if !met.is_empty() {
                let pos = self.body.position();
                self.publish(self.clock.now(), pos, Phase::Executing, met)
                    .await?;
            }
            return self.end_mission().await;
        }
        // A UAV whose failsafe left this sortie says so again with its landing: its UGV, which
        // waits for this state before it drives on, then waits for the plan of the rest too
        // (the first `Failsafe` may have gone nowhere, on a lost link; a UGV that went on
        // without it made the plan of the rest come too late: multihost at scaled:2).
        let left = leg
            .rv
            .map(|(_, r)| r.index as u32)
            .filter(|i| p.kind == VehicleKind::Uav && p.failsafe == Some(*i));
        let phase = match left {
            _ if p.seq == p.total => Phase::Done,
            Some(index) => Phase::Failsafe {
                index,
                point: p.failsafe_point,
                pack: p.failsafe_pack,
            },
            None => Phase::Executing,
        };
        let pos = self.body.position();
        let met = std::mem::take(&mut leg.met);
        self.publish(self.clock.now(), pos, phase, met).await?;
        if let Some((_, r)) = leg.rv {
            self.await_revision(leg, r.index as u32).await?;
        }
        Ok(if self.progress.seq < self.progress.total {
            Step::AwaitSegment
        } else {
            Step::Done
        })
    }
}
