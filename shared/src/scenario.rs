//! The scenario file's schema (docs/scenario.md). Unknown keys are refused: a typo in a
//! scenario must never be silently ignored.

use serde::{Deserialize, Serialize};

/// Vehicle id of the UAV when the scenario names none.
pub const DEFAULT_UAV_ID: &str = "uav1";
/// Vehicle id of the UGV when the scenario names none.
pub const DEFAULT_UGV_ID: &str = "ugv1";

/// A whole scenario file, as written. Paths are relative to the file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Scenario name; also names the mission.
    pub name: String,
    /// Free text shown in listings.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// How masks map to metres.
    pub map: MapSection,
    /// The UAV, its region and its energy budget.
    pub uav: UavSection,
    /// The UGV, its region and where it may drive.
    pub ugv: UgvSection,
    /// Where both start, the UAV docked on the UGV.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub launch: Option<Launch>,
}

/// `[map]`: the raster frame.
#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MapSection {
    /// Metres per pixel of every mask (or the rasterisation step of GeoJSON regions).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub resolution: Option<f64>,
    /// A "VC World File" giving the resolution and the georeference.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub world_file: Option<String>,
    /// Satellite backdrop, used only for pictures.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub image: Option<String>,
    /// Coordinates of GeoJSON regions: `"wgs84"` (longitude, latitude; the default) or `"local"`
    /// (metres in the map frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub crs: Option<String>,
}

/// How the UAV meets the UGV, for exports.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "lowercase")]
pub enum RendezvousStyle {
    /// Land on the UGV's pad.
    #[default]
    Land,
    /// Hover above the UGV at `rendezvous_altitude`.
    Hover,
}

/// `[uav]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct UavSection {
    /// Vehicle id (default `uav1`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub id: Option<String>,
    /// Mask (PNG) or GeoJSON of the region `M_a` the UAV covers.
    pub region: String,
    /// Sensor swath width `s_a`, metres.
    pub footprint: f64,
    /// Cruise speed `nu_a`, m/s.
    pub speed: f64,
    /// Flight time per charge `T`, seconds, take-off and landing included.
    pub battery: f64,
    /// Take-off duration `t_off`, seconds.
    pub takeoff: f64,
    /// Landing duration `t_lnd`, seconds.
    pub landing: f64,
    /// Seconds docked to charge from empty to full (0 = battery swap).
    pub recharge: f64,
    /// Seconds of battery the planner keeps in reserve: every planned sortie lasts at most
    /// `battery - reserve`; the runtime spends the reserve when the UGV falls behind and the
    /// UAV must fly to a new meeting point (default 0: the paper's plans).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reserve: Option<f64>,
    /// Gaps in the UAV's region narrower than this many metres (holes, thin walls, scanner
    /// noise, roads between fields) are flown across instead of splitting its lanes (default:
    /// twice the footprint; 0 keeps every gap).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_hole: Option<f64>,
    /// Cruise altitude above ground, metres (exports).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub altitude: Option<f64>,
    /// Land on the UGV or hover above it (exports).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rendezvous: Option<RendezvousStyle>,
    /// Hover height at a rendezvous, metres (exports).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rendezvous_altitude: Option<f64>,
}

/// `[ugv]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct UgvSection {
    /// Vehicle id (default `ugv1`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub id: Option<String>,
    /// Mask (PNG) or GeoJSON of the region `M_g` the UGV covers.
    pub region: String,
    /// Where the UGV may drive; default: its region.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub traversable: Option<String>,
    /// Sensor swath width `s_g`, metres.
    pub footprint: f64,
    /// Speed `nu_g`, m/s.
    pub speed: f64,
}

/// `[launch]`: map-frame metres.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Launch {
    /// East, metres.
    pub x: f64,
    /// North, metres.
    pub y: f64,
}

impl ScenarioFile {
    /// The UAV's vehicle id.
    pub fn uav_id(&self) -> &str {
        self.uav.id.as_deref().unwrap_or(DEFAULT_UAV_ID)
    }

    /// The UGV's vehicle id.
    pub fn ugv_id(&self) -> &str {
        self.ugv.id.as_deref().unwrap_or(DEFAULT_UGV_ID)
    }

    /// Every numeric field that must be positive (or non-negative) but is not, as
    /// `(field, problem)` pairs; empty when all are fine.
    pub fn number_problems(&self) -> Vec<(&'static str, String)> {
        let mut out = Vec::new();
        let mut positive = |field: &'static str, v: f64| {
            if !(v.is_finite() && v > 0.0) {
                out.push((field, format!("must be a positive number, got {v}")));
            }
        };
        positive("uav.footprint", self.uav.footprint);
        positive("uav.speed", self.uav.speed);
        positive("uav.battery", self.uav.battery);
        positive("ugv.footprint", self.ugv.footprint);
        positive("ugv.speed", self.ugv.speed);
        if let Some(r) = self.map.resolution {
            positive("map.resolution", r);
        }
        if let Some(a) = self.uav.altitude {
            positive("uav.altitude", a);
        }
        if let Some(a) = self.uav.rendezvous_altitude {
            positive("uav.rendezvous_altitude", a);
        }
        let mut non_negative = |field: &'static str, v: f64| {
            if !(v.is_finite() && v >= 0.0) {
                out.push((field, format!("must be zero or positive, got {v}")));
            }
        };
        non_negative("uav.takeoff", self.uav.takeoff);
        non_negative("uav.landing", self.uav.landing);
        non_negative("uav.recharge", self.uav.recharge);
        if let Some(h) = self.uav.min_hole {
            non_negative("uav.min_hole", h);
        }
        if let Some(r) = self.uav.reserve {
            if !(r.is_finite() && r >= 0.0) {
                out.push(("uav.reserve", format!("must be zero or positive, got {r}")));
            } else if r >= self.uav.battery {
                out.push((
                    "uav.reserve",
                    format!(
                        "must be less than uav.battery = {} s, got {r}",
                        self.uav.battery
                    ),
                ));
            }
        }
        if let Some(l) = self.launch {
            if !(l.x.is_finite() && l.y.is_finite()) {
                out.push(("launch", format!("must be finite, got ({}, {})", l.x, l.y)));
            }
        }
        out
    }
}
