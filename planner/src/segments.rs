//! A plan cut into the mission segments the runtime serves, one per vehicle and rendezvous.

use agcvg_shared::{Mode, Plan, Rendezvous, Segment, TrackPoint, VehicleKind};

/// Every vehicle's segments: segment `k` runs from the end of rendezvous `k - 1`'s landing (or
/// the start) to the end of rendezvous `k`'s; the last one to the end of the track.
/// `epoch` names the mission instance (`Segment::epoch`: when the mission was first planned).
pub fn split(plan: &Plan, mission: &str, epoch: u64) -> Vec<Segment> {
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
        // Segment k runs from where segment k - 1 ended to the first point at the end of
        // landing k (after it, at the same instant, may come a docked point and a take-off).
        let mut start = 0usize;
        let last = v.track.len().saturating_sub(1);
        for seq in 0..total {
            let end = match bounds.get(seq as usize) {
                Some(&e) => (start..=last)
                    .find(|&k| v.track[k].t >= e - 1e-9)
                    .unwrap_or(last),
                None => last,
            };
            let track: Vec<TrackPoint> = v.track[start..=end.max(start)].to_vec();
            out.push(Segment {
                mission: mission.into(),
                vehicle: v.id.clone(),
                kind: v.kind,
                seq,
                total,
                epoch,
                revision: 0,
                peer: peer.clone(),
                track,
                rendezvous: plan.rendezvous.get(seq as usize).copied(),
                landing: plan.params.uav.landing,
                battery: plan.params.uav.battery,
                recharge: plan.params.uav.recharge,
                sortie_start: plan.rendezvous.get(seq as usize).and_then(sortie_start),
                uav_speed: plan.params.uav.speed,
            });
            start = end;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::world::World;
    use crate::method::{plan, Method};

    /// Segments tile each track: joined back (boundary points shared) they give the track.
    #[test]
    fn segments_tile_the_tracks() {
        let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../scenarios/field-trial-small/scenario.toml");
        let world = World::load(&p).unwrap();
        let pl = plan(&world, Method::Agcvg).unwrap();
        let segs = split(&pl, "m", 0);
        for v in &pl.vehicles {
            let mine: Vec<&Segment> = segs.iter().filter(|s| s.vehicle == v.id).collect();
            assert_eq!(mine.len(), pl.rendezvous.len() + 1);
            // Each segment starts with the point the one before ended with.
            let mut joined: Vec<TrackPoint> = mine[0].track.clone();
            for s in &mine[1..] {
                assert_eq!(s.track.first(), joined.last(), "{} segment {}", v.id, s.seq);
                joined.extend_from_slice(&s.track[1..]);
            }
            assert_eq!(joined, v.track, "{}", v.id);
        }
    }
}
