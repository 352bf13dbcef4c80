//! Both tracks as LineStrings and the rendezvous as Points, in longitude/latitude (RFC 7946).

use agcvg_shared::{Georef, Plan, Point};
use serde_json::{json, Value};

/// The plan as a GeoJSON FeatureCollection.
pub fn write(plan: &Plan, g: &Georef) -> String {
    let ll = |p: Point| {
        let (lat, lon) = g.to_latlon(p);
        json!([lon, lat])
    };
    let mut features: Vec<Value> = plan
        .vehicles
        .iter()
        .map(|v| {
            json!({
                "type": "Feature",
                "properties": { "id": v.id, "kind": v.kind, "start": v.track.first().map(|p| p.t), "end": v.track.last().map(|p| p.t) },
                "geometry": { "type": "LineString", "coordinates": v.track.iter().map(|p| ll(p.pos())).collect::<Vec<_>>() },
            })
        })
        .collect();
    for r in &plan.rendezvous {
        features.push(json!({
            "type": "Feature",
            "properties": { "rendezvous": r.index, "uav_arrival": r.uav_arrival, "ugv_arrival": r.ugv_arrival, "landed": r.landed, "departure": r.departure },
            "geometry": { "type": "Point", "coordinates": ll(Point::new(r.x, r.y)) },
        }));
    }
    let doc = json!({ "type": "FeatureCollection", "features": features });
    serde_json::to_string_pretty(&doc).expect("JSON of plain values") + "\n"
}
