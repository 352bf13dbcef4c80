//! A plan cut into mission segments for the runtime, and an execution put back together as a
//! plan file (DESIGN.md section 7: the same validator checks an execution and a plan).

use crate::metrics;
use crate::world::World;
use agcvg_shared::{Mode, Plan, Rendezvous, Segment, TrackPoint, Vehicle, VehicleKind};

/// Every vehicle's segments: segment `k` runs from the end of rendezvous `k - 1`'s landing (or
/// the start) to the end of rendezvous `k`'s; the last one to the end of the track.
pub fn split(plan: &Plan, mission: &str) -> Vec<Segment> {
    let uav = plan
        .vehicle(VehicleKind::Uav)
        .map(|v| v.id.clone())
        .unwrap_or_default();
    let ugv = plan
        .vehicle(VehicleKind::Ugv)
        .map(|v| v.id.clone())
        .unwrap_or_default();
    // The take-off starting each rendezvous's sortie: the last take-off before the UAV arrives.
    let takeoffs: Vec<f64> = plan
        .vehicle(VehicleKind::Uav)
        .map(|v| {
            v.track
                .iter()
                .filter(|p| p.mode == Mode::Takeoff)
                .map(|p| p.t)
                .collect()
        })
        .unwrap_or_default();
    let sortie_start = |r: &Rendezvous| {
        takeoffs
            .iter()
            .copied()
            .filter(|&t| t <= r.uav_arrival + 1e-9)
            .fold(None, |_, t| Some(t))
    };
    let mut out = Vec::new();
    for v in &plan.vehicles {
        let peer = if v.kind == VehicleKind::Uav {
            ugv.clone()
        } else {
            uav.clone()
        };
        let bounds: Vec<f64> = plan.rendezvous.iter().map(|r| r.landed).collect();
        let total = bounds.len() as u32 + 1;
        let mut start = 0.0;
        for seq in 0..total {
            let end = bounds.get(seq as usize).copied();
            let track: Vec<TrackPoint> = v
                .track
                .iter()
                .filter(|p| p.t >= start - 1e-9 && end.is_none_or(|e| p.t <= e + 1e-9))
                .copied()
                .collect();
            out.push(Segment {
                mission: mission.into(),
                vehicle: v.id.clone(),
                kind: v.kind,
                seq,
                total,
                peer: peer.clone(),
                track,
                rendezvous: plan.rendezvous.get(seq as usize).copied(),
                landing: plan.params.uav.landing,
                battery: plan.params.uav.battery,
                recharge: plan.params.uav.recharge,
                sortie_start: plan.rendezvous.get(seq as usize).and_then(sortie_start),
                uav_speed: plan.params.uav.speed,
            });
            if let Some(e) = end {
                start = e;
            }
        }
    }
    out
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
    let metrics = metrics::compute(world, &uav, &ugv, rendezvous.len());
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
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::{plan, Method};

    /// Segments tile each track: joined back (boundary points shared) they give the track.
    #[test]
    fn segments_tile_the_tracks() {
        let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../scenarios/field-trial-small/scenario.toml");
        let world = World::load(&p).unwrap();
        let pl = plan(&world, Method::Agcvg).unwrap();
        let segs = split(&pl, "m");
        for v in &pl.vehicles {
            let mine: Vec<&Segment> = segs.iter().filter(|s| s.vehicle == v.id).collect();
            assert_eq!(mine.len(), pl.rendezvous.len() + 1);
            let mut joined: Vec<TrackPoint> = Vec::new();
            for s in mine {
                for p in &s.track {
                    match joined.last_mut() {
                        Some(l) if (l.t - p.t).abs() < 1e-9 && l.pos().dist(p.pos()) < 1e-9 => {
                            *l = *p
                        }
                        _ => joined.push(*p),
                    }
                }
            }
            assert_eq!(joined.len(), v.track.len(), "{}", v.id);
        }
    }
}
