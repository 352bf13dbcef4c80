//! Mission exports for real vehicles and ground tools: MAVLink WPL, QGroundControl `.plan`, the
//! paper's field-stack goal files, GeoJSON and CSV. This module only dispatches; each format has
//! its file.

mod frames;
mod geojson;
mod goals;
mod mission;
mod qgc;
mod table;
mod wpl;

pub use frames::{Axes, Axis};

use agcvg_shared::{Georef, Plan, Point, Vehicle, VehicleKind};
use std::str::FromStr;

/// An export format.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// MAVLink text mission (`QGC WPL 110`).
    Wpl,
    /// QGroundControl `.plan` JSON.
    QgcPlan,
    /// The paper's field stack: CSV goals `id, x, y, type, uav_id` in the vehicle's frame.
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
    /// Latitude/longitude are needed but the plan has no georeference.
    #[error("format `{0}` needs latitude/longitude, but the plan's scenario has no georeference (no world file, no longitude/latitude GeoJSON): give --origin LAT,LON of the launch point")]
    NoGeoref(&'static str),
}

/// Export settings.
#[derive(Clone, Debug)]
pub struct ExportOptions {
    /// Launch heading: where the vehicles' fronts point, degrees clockwise from north.
    pub heading_deg: f64,
    /// Axes of the UGV frame (default: x to the left, y forward).
    pub ugv_axes: Axes,
    /// Axes of the UAV frame (default: x forward, y to the right).
    pub uav_axes: Axes,
    /// The UAV frame's origin in the UGV frame, metres (default (0, 1), as in the paper).
    pub uav_origin: (f64, f64),
    /// Latitude/longitude of the launch point, overriding the plan's georeference.
    pub origin: Option<(f64, f64)>,
}

impl Default for ExportOptions {
    fn default() -> Self {
        ExportOptions {
            heading_deg: 0.0,
            ugv_axes: Axes(Axis::Left, Axis::Forward),
            uav_axes: Axes(Axis::Forward, Axis::Right),
            uav_origin: (0.0, 1.0),
            origin: None,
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
) -> Result<String, ExportError> {
    match format {
        Format::Wpl => {
            let g = georef(plan, opts, "wpl")?;
            let v = uav(plan, vehicle_id, "wpl")?;
            Ok(wpl::write(&mission::items(plan, v, &g)))
        }
        Format::QgcPlan => {
            let g = georef(plan, opts, "qgc-plan")?;
            let v = uav(plan, vehicle_id, "qgc-plan")?;
            Ok(qgc::write(plan, &mission::items(plan, v, &g)))
        }
        Format::Goals => {
            let v = vehicle(plan, vehicle_id, "goals")?;
            Ok(goals::write(plan, v, opts))
        }
        Format::GeoJson => {
            let g = georef(plan, opts, "geojson")?;
            Ok(geojson::write(plan, &g))
        }
        Format::Csv => {
            let v = vehicle(plan, vehicle_id, "csv")?;
            Ok(table::write(v))
        }
    }
}
