//! Mission exports for real vehicles and ground tools: MAVLink WPL, QGroundControl `.plan`, the
//! paper's field-stack goal files, GeoJSON and CSV. This module only dispatches; each format has
//! its file, and `mission` turns a UAV track into MAVLink items for both MAVLink formats.

mod fence;
mod frames;
mod geojson;
mod goals;
mod inside;
mod mission;
mod qgc;
mod table;
mod wpl;

pub use fence::{fence, rally_points, DEFAULT_FENCE_MARGIN};
pub use frames::{Axes, Axis, FramePreset, Frames, UavOrigin};
pub use inside::{keep_inside, Moved, INSIDE_SEARCH_M};
pub use mission::{sorties, Item as MissionItem, SortieSpan};

use agcvg_shared::{Georef, Plan, Point, Vehicle, VehicleKind};
use std::str::FromStr;

/// An export format.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// MAVLink text mission (`QGC WPL 110`).
    Wpl,
    /// QGroundControl `.plan` JSON.
    QgcPlan,
    /// The paper's field stack: CSV goals `id, x, y, type[, N]` in the vehicle's frame.
    Goals,
    /// Both tracks and the rendezvous as a GeoJSON FeatureCollection.
    GeoJson,
    /// `t, x, y, mode` per track point, map frame.
    Csv,
}

impl FromStr for Format {
    type Err = ExportError;
    fn from_str(s: &str) -> Result<Self, ExportError> {
        Ok(match s {
            "wpl" => Format::Wpl,
            "qgc-plan" => Format::QgcPlan,
            "goals" => Format::Goals,
            "geojson" => Format::GeoJson,
            "csv" => Format::Csv,
            other => return Err(ExportError::UnknownFormat(other.into())),
        })
    }
}

/// Why an export cannot be written.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// Not a known format name.
    #[error("unknown format `{0}` (known: wpl, qgc-plan, goals, geojson, csv)")]
    UnknownFormat(String),
    /// No vehicle with that id in the plan.
    #[error("no vehicle `{id}` in the plan (it has: {known})")]
    UnknownVehicle {
        /// The id asked for.
        id: String,
        /// The plan's vehicle ids.
        known: String,
    },
    /// The format needs a vehicle.
    #[error("format `{0}` needs --vehicle")]
    NeedsVehicle(&'static str),
    /// The format is for a UAV.
    #[error("format `{format}` is a flight mission; `{id}` is a UGV")]
    NotAUav {
        /// Format name.
        format: &'static str,
        /// The vehicle.
        id: String,
    },
    /// The UAV's number for `rv` rows cannot be read off its id.
    #[error("the UAV id `{0}` does not end in a number: give --uav-number N for the rv rows")]
    NoUavNumber(String),
    /// The UAV never takes off.
    #[error("`{0}` never takes off: there is no flight mission to write")]
    NoSortie(String),
    /// Latitude/longitude are needed but the plan has no georeference.
    #[error("format `{0}` needs latitude/longitude, but the plan's scenario has no georeference (no world file, no longitude/latitude GeoJSON): give --origin LAT,LON of the launch point")]
    NoGeoref(&'static str),
}

/// The autopilot a QGroundControl `.plan` is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Firmware {
    /// PX4 (MAV_AUTOPILOT_PX4, 12).
    #[default]
    Px4,
    /// ArduPilot (MAV_AUTOPILOT_ARDUPILOTMEGA, 3).
    ArduPilot,
    /// Any (MAV_AUTOPILOT_GENERIC, 0).
    Generic,
}

impl Firmware {
    /// The MAV_AUTOPILOT value.
    pub fn mav_autopilot(self) -> u8 {
        match self {
            Firmware::Px4 => 12,
            Firmware::ArduPilot => 3,
            Firmware::Generic => 0,
        }
    }
}

/// Export settings.
#[derive(Clone, Debug, Default)]
pub struct ExportOptions {
    /// Launch heading: where the vehicles' fronts point, degrees clockwise from north.
    pub heading_deg: f64,
    /// The goal files' frames (default: REP-103).
    pub frames: Frames,
    /// Metres taken off every UGV goal's y, for a stack that adds them back.
    pub ugv_y_bias: f64,
    /// The UAV's number on the UGV's `rv` rows (default: the UAV id's trailing digits).
    pub uav_number: Option<u32>,
    /// Latitude/longitude of the launch point, overriding the plan's georeference.
    pub origin: Option<(f64, f64)>,
    /// The autopilot of a `.plan`.
    pub firmware: Firmware,
    /// Flight missions' altitudes above mean sea level, the launch point at this altitude
    /// (metres AMSL); `None`: relative to home (the autopilot's launch point).
    pub home_amsl: Option<f64>,
    /// A `.plan`'s inclusion fence: metres beyond the tracks' convex hull.
    pub fence_margin: f64,
}

/// What an export wrote: one file, or (a land-style flight mission) one file per sortie.
#[derive(Clone, Debug, PartialEq)]
pub enum Export {
    /// One file.
    File(String),
    /// One mission per sortie, in order.
    Sorties(Vec<String>),
}

impl Export {
    /// The files, in order.
    pub fn files(&self) -> Vec<&str> {
        match self {
            Export::File(s) => vec![s.as_str()],
            Export::Sorties(v) => v.iter().map(String::as_str).collect(),
        }
    }
}

fn launch(plan: &Plan) -> Point {
    Point::new(plan.params.launch.x, plan.params.launch.y)
}

/// The georeference an export uses: `--origin` (a tangent plane at the launch point) or the plan's.
pub fn georef(
    plan: &Plan,
    opts: &ExportOptions,
    format: &'static str,
) -> Result<Georef, ExportError> {
    match (opts.origin, &plan.georef) {
        (Some((lat, lon)), _) => Ok(Georef::tangent(lat, lon, launch(plan))),
        (None, Some(g)) => Ok(g.clone()),
        (None, None) => Err(ExportError::NoGeoref(format)),
    }
}

fn vehicle<'p>(
    plan: &'p Plan,
    id: Option<&str>,
    format: &'static str,
) -> Result<&'p Vehicle, ExportError> {
    let id = id.ok_or(ExportError::NeedsVehicle(format))?;
    plan.vehicles
        .iter()
        .find(|v| v.id == id)
        .ok_or_else(|| ExportError::UnknownVehicle {
            id: id.into(),
            known: plan
                .vehicles
                .iter()
                .map(|v| v.id.as_str())
                .collect::<Vec<_>>()
                .join(", "),
        })
}

fn uav<'p>(
    plan: &'p Plan,
    id: Option<&str>,
    format: &'static str,
) -> Result<&'p Vehicle, ExportError> {
    let v = vehicle(plan, id, format)?;
    if v.kind != VehicleKind::Uav {
        return Err(ExportError::NotAUav {
            format,
            id: v.id.clone(),
        });
    }
    Ok(v)
}

/// Writes `plan` (or one of its vehicles) in `format`.
pub fn export(
    plan: &Plan,
    vehicle_id: Option<&str>,
    format: Format,
    opts: &ExportOptions,
) -> Result<Export, ExportError> {
    let flight = |name: &'static str, write: &dyn Fn(&[mission::Item]) -> String| {
        let g = georef(plan, opts, name)?;
        let v = uav(plan, vehicle_id, name)?;
        let mut missions = mission::missions(plan, v, &g);
        if let Some(h) = opts.home_amsl {
            for m in &mut missions {
                mission::to_amsl(m, h);
            }
        }
        if missions.is_empty() {
            return Err(ExportError::NoSortie(v.id.clone()));
        }
        let files: Vec<String> = missions.iter().map(|m| write(m)).collect();
        Ok(if land_style(plan) {
            Export::Sorties(files)
        } else {
            Export::File(files.into_iter().next().unwrap_or_default())
        })
    };
    match format {
        Format::Wpl => flight("wpl", &wpl::write),
        Format::QgcPlan => {
            let g = georef(plan, opts, "qgc-plan")?;
            let fence = fence::fence(plan, opts.fence_margin);
            let rally = fence::rally_points(plan);
            let rv_alt = plan
                .params
                .uav
                .rendezvous_altitude
                .unwrap_or(mission::DEFAULT_RENDEZVOUS_ALTITUDE);
            let extras = qgc::Extras {
                fence: fence.iter().map(|p| g.to_latlon(*p)).collect(),
                rally: rally
                    .iter()
                    .map(|p| {
                        let (lat, lon) = g.to_latlon(*p);
                        (lat, lon, rv_alt)
                    })
                    .collect(),
            };
            flight("qgc-plan", &|m| qgc::write(plan, m, opts.firmware, &extras))
        }
        Format::Goals => {
            let v = vehicle(plan, vehicle_id, "goals")?;
            goals::write(plan, v, opts).map(Export::File)
        }
        Format::GeoJson => {
            let g = georef(plan, opts, "geojson")?;
            Ok(Export::File(geojson::write(plan, &g)))
        }
        Format::Csv => {
            let v = vehicle(plan, vehicle_id, "csv")?;
            Ok(Export::File(table::write(v)))
        }
    }
}

/// Whether the UAV lands on the UGV (one flight mission per sortie) rather than hovering.
pub fn land_style(plan: &Plan) -> bool {
    plan.params.uav.rendezvous.unwrap_or_default() == agcvg_shared::RendezvousStyle::Land
}
