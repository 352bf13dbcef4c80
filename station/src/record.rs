//! The execution record: what the vehicles report (their executed track points and the
//! rendezvous as they occurred) assembled per mission, and written as a plan file (docs/plan-file.md:
//! the same validator checks an execution and a plan).

use agcvg_planner::{compute_metrics, World};
use agcvg_shared::{
    CommandRecord, Mode, Phase, Plan, Provenance, Rendezvous, TrackPoint, Vehicle, VehicleKind,
    VehicleState,
};
use std::collections::BTreeMap;
use std::path::Path;

/// One mission's execution as the vehicles report it.
pub struct Recorder {
    ids: Vec<(String, VehicleKind)>,
    tracks: BTreeMap<String, Vec<TrackPoint>>,
    /// Where each point of `tracks` came from (the same length).
    origins: BTreeMap<String, Vec<Origin>>,
    /// Journal reads not merged, per vehicle, with why.
    refused: BTreeMap<String, Vec<String>>,
    rendezvous: BTreeMap<usize, Rendezvous>,
    done: BTreeMap<String, bool>,
    /// What the record may stray from the model (vehicles that report where they are).
    tolerance: Option<agcvg_shared::Tolerance>,
    /// The operator's commands the vehicles accepted, by (vehicle, id).
    commands: BTreeMap<(String, u64), CommandRecord>,
    /// The vehicles that ended the mission on the operator's command.
    ended: std::collections::BTreeSet<String>,
}

/// Where a recorded point came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Origin {
    /// A state the service received live.
    Live,
    /// The vehicle's journal, read by the service: a point it had not received live.
    Journal,
}

/// Whether two reported points are the same point.
fn same(a: &TrackPoint, b: &TrackPoint) -> bool {
    (a.t - b.t).abs() <= 1e-9 && a.pos().dist(b.pos()) <= 1e-9
}

impl Recorder {
    /// The same record, validated within `tolerance` (none: the model exactly).
    pub fn with_tolerance(mut self, tolerance: Option<agcvg_shared::Tolerance>) -> Self {
        self.tolerance = tolerance;
        self
    }

    /// An empty record for the vehicles of `plan`.
    pub fn new(plan: &Plan) -> Self {
        Recorder {
            ids: plan
                .vehicles
                .iter()
                .map(|v| (v.id.clone(), v.kind))
                .collect(),
            tracks: BTreeMap::new(),
            origins: BTreeMap::new(),
            refused: BTreeMap::new(),
            rendezvous: BTreeMap::new(),
            done: BTreeMap::new(),
            tolerance: None,
            commands: BTreeMap::new(),
            ended: Default::default(),
        }
    }

    /// Takes in one state: its executed points (a point repeating the last one replaces it; a
    /// point earlier than the last is one already recorded, from a journal read, and is
    /// skipped), its rendezvous, and whether the vehicle is done.
    pub fn absorb(&mut self, st: &VehicleState) {
        self.take_in(st, Origin::Live);
    }

    /// [`Recorder::absorb`] of a state from `origin`.
    fn take_in(&mut self, st: &VehicleState, origin: Origin) {
        let track = self.tracks.entry(st.vehicle.clone()).or_default();
        let origins = self.origins.entry(st.vehicle.clone()).or_default();
        for p in &st.executed {
            match track.last_mut() {
                Some(l) if same(l, p) => *l = *p,
                Some(l) if p.t < l.t - 1e-9 => {}
                _ => {
                    track.push(*p);
                    origins.push(origin);
                }
            }
        }
        for r in &st.rendezvous {
            self.rendezvous.insert(r.index, *r);
        }
        for c in &st.commands {
            self.commands
                .entry((st.vehicle.clone(), c.id))
                .or_insert(CommandRecord {
                    vehicle: st.vehicle.clone(),
                    id: c.id,
                    order: c.order,
                    t: c.t,
                });
        }
        match st.phase {
            Phase::Done => {
                self.done.insert(st.vehicle.clone(), true);
            }
            Phase::Ended { .. } => {
                self.done.insert(st.vehicle.clone(), true);
                self.ended.insert(st.vehicle.clone());
            }
            _ => {}
        }
    }

    /// Whether a vehicle ended the mission on the operator's command (the record is then of
    /// what ran, the rest not executed).
    pub fn ended(&self) -> bool {
        !self.ended.is_empty()
    }

    /// The operator's commands accepted so far, in time order.
    pub fn commands(&self) -> Vec<CommandRecord> {
        let mut c: Vec<CommandRecord> = self.commands.values().cloned().collect();
        c.sort_by(|a, b| a.t.total_cmp(&b.t).then_with(|| a.vehicle.cmp(&b.vehicle)));
        c
    }

    /// Rebuilds `vehicle`'s record from its journal (every state it published, in order): the
    /// journal holds what the service may have missed. Points recorded after the journal's
    /// last one (live states that came in while the journal was being read) stay after it.
    ///
    /// A point the record held already keeps where it came from; the others are the journal's.
    pub fn rebuild(&mut self, vehicle: &str, journal: &[VehicleState]) {
        let since = self.tracks.remove(vehicle).unwrap_or_default();
        let since_origins = self.origins.remove(vehicle).unwrap_or_default();
        let was_done = self.done.remove(vehicle).unwrap_or(false);
        for st in journal {
            self.take_in(st, Origin::Journal);
        }
        let end = self.last_t(vehicle).unwrap_or(f64::NEG_INFINITY);
        let track = self.tracks.entry(vehicle.to_string()).or_default();
        let origins = self.origins.entry(vehicle.to_string()).or_default();
        for (p, o) in track.iter().zip(origins.iter_mut()) {
            let from = since.partition_point(|q| q.t < p.t - 1e-9);
            let held = since[from..]
                .iter()
                .zip(&since_origins[from..])
                .take_while(|(q, _)| q.t <= p.t + 1e-9)
                .find(|(q, _)| same(p, q));
            if let Some((_, was)) = held {
                *o = *was;
            }
        }
        for (p, o) in since.into_iter().zip(since_origins) {
            if p.t > end + 1e-9 {
                track.push(p);
                origins.push(o);
            }
        }
        if was_done {
            self.done.insert(vehicle.to_string(), true);
        }
    }

    /// Notes that a read of `vehicle`'s journal was not merged, and why (the record's
    /// provenance says so).
    pub fn refuse_journal(&mut self, vehicle: &str, why: String) {
        self.refused
            .entry(vehicle.to_string())
            .or_default()
            .push(why);
    }

    /// Where each vehicle's recorded points came from.
    pub fn provenance(&self) -> Vec<Provenance> {
        self.ids
            .iter()
            .map(|(id, _)| {
                let origins = self.origins.get(id).map_or(&[][..], Vec::as_slice);
                let count = |o: Origin| origins.iter().filter(|x| **x == o).count();
                Provenance {
                    vehicle: id.clone(),
                    live_points: count(Origin::Live),
                    journal_points: count(Origin::Journal),
                    journals_refused: self.refused.get(id).cloned().unwrap_or_default(),
                }
            })
            .collect()
    }

    /// The first point of `vehicle`'s record (as taken in so far) that `journal` does not
    /// hold, up to the journal's last point: a journal that lacks what the vehicle said live
    /// is damaged, or is not the vehicle's (`None`: it holds every one).
    pub fn contradiction(&self, vehicle: &str, journal: &[VehicleState]) -> Option<TrackPoint> {
        let mut held: Vec<TrackPoint> = journal
            .iter()
            .flat_map(|s| s.executed.iter().copied())
            .collect();
        held.sort_by(|a, b| a.t.total_cmp(&b.t));
        let end = held.last()?.t;
        self.tracks
            .get(vehicle)?
            .iter()
            .take_while(|p| p.t <= end + 1e-9)
            .find(|p| {
                let from = held.partition_point(|q| q.t < p.t - 1e-9);
                !held[from..]
                    .iter()
                    .take_while(|q| q.t <= p.t + 1e-9)
                    .any(|q| same(p, q))
            })
            .copied()
    }

    /// The time of `vehicle`'s last recorded point, if any.
    pub fn last_t(&self, vehicle: &str) -> Option<f64> {
        self.tracks.get(vehicle)?.last().map(|p| p.t)
    }

    /// Whether every vehicle of the mission said it is done.
    pub fn complete(&self) -> bool {
        self.ids
            .iter()
            .all(|(id, _)| self.done.get(id).copied().unwrap_or(false))
    }

    /// The execution so far, as a plan file.
    pub fn execution(&self, world: &World, planned: &Plan) -> Plan {
        let tracks = self
            .ids
            .iter()
            .map(|(id, kind)| {
                (
                    id.clone(),
                    *kind,
                    self.tracks.get(id).cloned().unwrap_or_default(),
                )
            })
            .collect();
        let mut exec = execution_plan(
            world,
            planned,
            tracks,
            self.rendezvous.values().copied().collect(),
        );
        exec.provenance = self.provenance();
        exec.tolerance = self.tolerance;
        exec.commands = self.commands();
        exec
    }
}

/// The `method` of a record written before its mission ended.
pub const PARTIAL: &str = "executed-partial";

/// The `method` of the record of a mission the operator ended (what ran; the rest not
/// executed).
pub const ENDED: &str = "executed-ended";

/// An execution record judged against its scenario: every rule, coverage too, unless the
/// operator ended the mission ([`ENDED`]): then what ran is held to every rule but coverage.
pub fn judge(exec: &Plan, world: &World) -> agcvg_planner::Report {
    let opts = match exec.method == ENDED {
        true => agcvg_planner::ValidateOptions {
            min_coverage: 0.0,
            ..Default::default()
        },
        false => agcvg_planner::ValidateOptions::default(),
    };
    agcvg_planner::validate(exec, world, opts)
}

/// Writes an execution (pretty JSON, the plan file format) atomically: to a temporary file in
/// the same folder, flushed to disk, then renamed over `path`, so a reader never sees half a
/// record and a crash leaves the previous one. A symbolic link at `path` is refused (never
/// written through). `-` writes it to stdout.
pub fn write_record(path: &Path, exec: &Plan) -> std::io::Result<()> {
    let mut text = serde_json::to_string_pretty(exec).expect("plans serialise");
    if crate::is_stdio(path) {
        text.push('\n');
    }
    crate::files::write_atomic(path, text.as_bytes())
}

/// An execution as a plan file: the tracks as flown, the rendezvous as they occurred, metrics
/// recomputed from the tracks; `method` is `executed`.
pub fn execution_plan(
    world: &World,
    planned: &Plan,
    tracks: Vec<(String, VehicleKind, Vec<TrackPoint>)>,
    rendezvous: Vec<Rendezvous>,
) -> Plan {
    let vehicles: Vec<Vehicle> = tracks
        .into_iter()
        .map(|(id, kind, track)| Vehicle { id, kind, track })
        .collect();
    let find = |k: VehicleKind| {
        vehicles
            .iter()
            .find(|v| v.kind == k)
            .map(|v| v.track.clone())
            .unwrap_or_default()
    };
    let (uav, ugv) = (find(VehicleKind::Uav), find(VehicleKind::Ugv));
    let mut vehicles = vehicles;
    let uav = ride_with_carrier(&uav, &ugv);
    if let Some(v) = vehicles.iter_mut().find(|v| v.kind == VehicleKind::Uav) {
        v.track = uav.clone();
    }
    let metrics = compute_metrics(world, &uav, &ugv, rendezvous.len());
    Plan {
        format: planned.format.clone(),
        version: planned.version,
        scenario: planned.scenario.clone(),
        method: "executed".into(),
        params: planned.params.clone(),
        vehicles,
        rendezvous,
        metrics,
        georef: planned.georef.clone(),
        provenance: Vec::new(),
        tolerance: None,
        commands: Vec::new(),
    }
}

/// A docked UAV goes where its carrier goes: while the UAV's track says `Docked`, its points are
/// the UGV's as the UGV reported them (the UAV's agent plays its ride on its own clock and
/// cannot see a UGV held up under it; the UAV waits for the UGV before it takes off), and a UAV
/// docked at its track's end rides to the UGV's end. Landings and take-offs are left as flown:
/// there the validator checks both vehicles agree.
pub fn ride_with_carrier(uav: &[TrackPoint], ugv: &[TrackPoint]) -> Vec<TrackPoint> {
    if ugv.is_empty() {
        return uav.to_vec();
    }
    let mut out = Vec::with_capacity(uav.len());
    for (i, p) in uav.iter().enumerate() {
        if p.mode != Mode::Docked {
            out.push(*p);
            continue;
        }
        let at = agcvg_planner::position_at(ugv, p.t);
        out.push(TrackPoint {
            x: at.x,
            y: at.y,
            ..*p
        });
        // Up to its next point; docked at its track's end, to the UGV's end (its agent ends
        // the mission on its own clock, and a UGV held up under it, its agent down or
        // stalled, drives on with it aboard).
        let until = uav.get(i + 1).map_or(f64::INFINITY, |next| next.t - 1e-9);
        let k = ugv.partition_point(|g| g.t <= p.t + 1e-9);
        for g in ugv[k..].iter().take_while(|g| g.t < until) {
            out.push(TrackPoint {
                t: g.t,
                x: g.x,
                y: g.y,
                mode: Mode::Docked,
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan() -> Plan {
        let p = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../scenarios/field-trial-small/scenario.toml");
        let world = World::load(&p).unwrap();
        agcvg_planner::plan(&world, agcvg_planner::Method::Agcvg).unwrap()
    }

    /// A record replaces the previous one whole, leaves no temporary file, and a symbolic link
    /// at the path is refused with its target untouched.
    #[test]
    fn records_are_written_atomically_and_never_through_a_symlink() {
        let dir = std::env::temp_dir().join(format!("agcvg-record-atomic-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("executed.json");
        std::fs::write(&path, "old").unwrap();
        let p = plan();
        write_record(&path, &p).unwrap();
        let written = std::fs::read_to_string(&path).unwrap();
        assert_eq!(written, serde_json::to_string_pretty(&p).unwrap());
        let names: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names.len(), 1, "only the record: {names:?}");
        #[cfg(unix)]
        {
            let target = dir.join("precious.txt");
            std::fs::write(&target, "keep me").unwrap();
            let link = dir.join("link.json");
            std::os::unix::fs::symlink(&target, &link).unwrap();
            let e = write_record(&link, &p).unwrap_err();
            assert!(e.to_string().contains("symbolic link"), "{e}");
            assert_eq!(std::fs::read_to_string(&target).unwrap(), "keep me");
        }
    }

    fn tp(t: f64, x: f64, mode: Mode) -> TrackPoint {
        TrackPoint { t, x, y: 0.0, mode }
    }

    /// A UGV held up 5 s under its docked UAV: the UAV's ride follows the UGV's reported track,
    /// its landing and take-off stay as flown.
    #[test]
    fn a_docked_uav_rides_where_its_ugv_went() {
        let ugv = [
            tp(0.0, 0.0, Mode::Wait),
            tp(2.0, 0.0, Mode::Drive),
            tp(4.0, 1.0, Mode::Wait),
            tp(9.0, 1.0, Mode::Drive),
            tp(11.0, 2.0, Mode::Wait),
            tp(13.0, 2.0, Mode::Drive),
        ];
        // The UAV played its ride as planned (at x = 2 by t = 6) and waited for the UGV.
        let uav = [
            tp(0.0, 0.0, Mode::Landing),
            tp(2.0, 0.0, Mode::Docked),
            tp(6.0, 2.0, Mode::Docked),
            tp(11.0, 2.0, Mode::Takeoff),
            tp(13.0, 2.0, Mode::Cover),
        ];
        let rode = ride_with_carrier(&uav, &ugv);
        for t in [2.0, 4.0, 6.0, 9.0] {
            let (a, b) = (
                agcvg_planner::position_at(&rode, t),
                agcvg_planner::position_at(&ugv, t),
            );
            assert!(a.dist(b) < 1e-9, "t = {t}: UAV {a:?}, UGV {b:?}");
        }
        assert_eq!(rode.first(), uav.first(), "the landing as flown");
        assert_eq!(rode[rode.len() - 2..], uav[3..], "the take-off as flown");
        let times: Vec<f64> = rode.iter().map(|p| p.t).collect();
        assert!(times.windows(2).all(|w| w[0] < w[1]), "{times:?}");
    }

    /// The mission's last ride: the UAV's agent ended on its own clock at t = 6 (as planned);
    /// the UGV, held up 5 s under it, reached the end at t = 11. The UAV ends where and when the
    /// UGV did (a track cut at t = 6 left it 1 m short: "the UAV does not end on the UGV").
    #[test]
    fn a_uav_docked_at_the_end_rides_to_the_ugvs_end() {
        let ugv = [
            tp(0.0, 0.0, Mode::Wait),
            tp(2.0, 0.0, Mode::Drive),
            tp(9.0, 1.0, Mode::Drive),
            tp(11.0, 2.0, Mode::Wait),
        ];
        let uav = [
            tp(0.0, 0.0, Mode::Landing),
            tp(2.0, 0.0, Mode::Docked),
            tp(6.0, 2.0, Mode::Docked),
        ];
        let rode = ride_with_carrier(&uav, &ugv);
        let (a, b) = (rode.last().unwrap(), ugv.last().unwrap());
        assert_eq!((a.t, a.x, a.mode), (b.t, b.x, Mode::Docked), "{rode:?}");
        let times: Vec<f64> = rode.iter().map(|p| p.t).collect();
        assert!(times.windows(2).all(|w| w[0] < w[1]), "{times:?}");
    }

    fn state(t: &[f64], phase: Phase) -> VehicleState {
        VehicleState {
            mission: "m".into(),
            vehicle: "ugv1".into(),
            completed: 0,
            point: None,
            t: t.last().copied().unwrap_or(0.0),
            x: 0.0,
            y: 0.0,
            mode: agcvg_shared::Mode::Drive,
            battery: 60.0,
            margin: None,
            phase,
            delay: 0.0,
            executed: t
                .iter()
                .map(|&t| TrackPoint {
                    t,
                    x: t,
                    y: 0.0,
                    mode: agcvg_shared::Mode::Drive,
                })
                .collect(),
            rendezvous: vec![],
            start_ms: None,
            commands: Vec::new(),
        }
    }

    /// A journal read that began before the link came back ends before the live states that
    /// came in meanwhile: the gap is filled from it and the live points stay after it.
    #[test]
    fn a_journal_read_fills_the_gap_and_keeps_what_came_in_since() {
        let mut r = Recorder::new(&plan());
        r.absorb(&state(&[0.0, 1.0, 2.0], Phase::Executing));
        // The link is down from t = 2 to t = 6; live states again from t = 7.
        r.absorb(&state(&[7.0, 8.0], Phase::Executing));
        let journal = [
            state(&[0.0, 1.0, 2.0], Phase::Executing),
            state(&[3.0, 4.0, 5.0], Phase::Executing),
            state(&[6.0, 7.0], Phase::Executing),
        ];
        r.rebuild("ugv1", &journal);
        let ts: Vec<f64> = r.tracks["ugv1"].iter().map(|p| p.t).collect();
        assert_eq!(ts, [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]);
        // The provenance: 0, 1, 2, 7, 8 came in live; 3 to 6 only the journal held.
        let from = &r.provenance()[1];
        assert_eq!(from.vehicle, "ugv1");
        assert_eq!((from.live_points, from.journal_points), (5, 4), "{from:?}");
        r.refuse_journal("ugv1", "damaged".into());
        let exec = r.execution(
            &World::load(
                Path::new(env!("CARGO_MANIFEST_DIR"))
                    .join("../scenarios/field-trial-small/scenario.toml"),
            )
            .unwrap(),
            &plan(),
        );
        assert_eq!(exec.provenance[1].journals_refused, ["damaged"]);
        // Done said live is kept even when the journal read is older.
        r.absorb(&state(&[9.0], Phase::Done));
        r.rebuild("ugv1", &journal);
        assert_eq!(r.tracks["ugv1"].last().map(|p| p.t), Some(9.0));
        assert_eq!(r.done.get("ugv1"), Some(&true));
    }

    /// A journal that holds every point taken in live (up to its end) agrees with the record,
    /// one cut short too (what came after stays); one that lacks a live point in its middle
    /// (damaged, its middle lost) or moved one is a contradiction, named by the point.
    #[test]
    fn a_journal_without_a_live_point_contradicts_the_record() {
        let mut r = Recorder::new(&plan());
        r.absorb(&state(&[0.0, 1.0, 2.0, 3.0], Phase::Executing));
        let whole = [
            state(&[0.0, 1.0], Phase::Executing),
            state(&[2.0, 3.0, 4.0], Phase::Executing),
        ];
        assert!(r.contradiction("ugv1", &whole).is_none());
        assert!(r.contradiction("ugv1", &whole[..1]).is_none(), "cut short");
        let holed = [
            state(&[0.0, 1.0], Phase::Executing),
            state(&[3.0, 4.0], Phase::Executing),
        ];
        assert_eq!(r.contradiction("ugv1", &holed).map(|p| p.t), Some(2.0));
        let mut moved = whole.clone();
        moved[0].executed[1].x += 1.0;
        assert_eq!(r.contradiction("ugv1", &moved).map(|p| p.t), Some(1.0));
        assert!(
            r.contradiction("ugv1", &[]).is_none(),
            "an empty journal merges nothing"
        );
    }
}
