//! `export`: a plan in a vehicle's or a ground tool's own format.

use super::{emit, read_plan, write_file};
use agcvg_planner::{export, Axes, ExportFormat, ExportOptions};
use agcvg_shared::Georef;
use anyhow::Result;
use clap::ValueEnum;
use std::path::PathBuf;
use std::str::FromStr;

/// Write a plan for a vehicle's own stack or a ground tool.
///
/// Formats: wpl (MAVLink `QGC WPL 110`: home, take-off, waypoints, land or hover-and-hold at
/// each rendezvous, relative altitude from `[uav] altitude`), qgc-plan (QGroundControl .plan),
/// goals (the paper's field-stack CSV `id, x, y, type, uav_id` in the vehicle's frame,
/// relative to launch), geojson (both tracks and the rendezvous, longitude/latitude), csv
/// (`t,x,y,mode` per track point, map frame). Latitude/longitude come from the scenario's
/// world file or GeoJSON, or from --origin.
#[derive(clap::Args)]
pub struct ExportArgs {
    /// The plan file (JSON).
    plan: PathBuf,
    /// Vehicle id (`uav1`, `ugv1`, ...); geojson always writes both.
    #[arg(long)]
    vehicle: Option<String>,
    /// The format.
    #[arg(long, value_enum)]
    format: FormatArg,
    /// Output file; stdout when absent.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Latitude,longitude of the launch point (degrees; latitude -90 to 90, longitude -180 to
    /// 180), for plans without a georeference.
    #[arg(long, value_name = "LAT,LON", allow_hyphen_values = true, value_parser = parse_origin)]
    origin: Option<Pair>,
    /// Launch heading: where the vehicles' fronts point, degrees clockwise from north (-360 to
    /// 360).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true, value_parser = parse_heading)]
    heading: f64,
    /// Axes of the UGV frame, X,Y (forward, back, left, right, east, west, north, south).
    #[arg(long, default_value = "left,forward")]
    ugv_axes: Axes,
    /// Axes of the UAV frame, X,Y.
    #[arg(long, default_value = "forward,right")]
    uav_axes: Axes,
    /// Origin of the UAV frame in the UGV frame, X,Y metres (the paper: 0,1).
    #[arg(long, default_value = "0,1", allow_hyphen_values = true)]
    uav_origin: Pair,
}

/// An export format on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum FormatArg {
    /// MAVLink text mission (`QGC WPL 110`).
    Wpl,
    /// QGroundControl `.plan` JSON.
    QgcPlan,
    /// The paper's field stack: CSV goals in the vehicle's frame.
    Goals,
    /// Both tracks and the rendezvous as GeoJSON.
    Geojson,
    /// `t, x, y, mode` per track point, map frame.
    Csv,
}

impl From<FormatArg> for ExportFormat {
    fn from(f: FormatArg) -> Self {
        match f {
            FormatArg::Wpl => ExportFormat::Wpl,
            FormatArg::QgcPlan => ExportFormat::QgcPlan,
            FormatArg::Goals => ExportFormat::Goals,
            FormatArg::Geojson => ExportFormat::GeoJson,
            FormatArg::Csv => ExportFormat::Csv,
        }
    }
}

/// Two comma-separated numbers, `A,B`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Pair(f64, f64);

impl FromStr for Pair {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (a, b) = s
            .split_once(',')
            .ok_or_else(|| format!("expected two numbers A,B, got `{s}`"))?;
        let num = |v: &str| {
            v.trim()
                .parse::<f64>()
                .map_err(|_| format!("`{v}` is not a number"))
        };
        Ok(Pair(num(a)?, num(b)?))
    }
}

/// A latitude,longitude pair in range.
fn parse_origin(s: &str) -> Result<Pair, String> {
    let p: Pair = s.parse()?;
    if !(p.0.is_finite() && (-90.0..=90.0).contains(&p.0)) {
        return Err(format!(
            "latitude {} is not between -90 and 90 degrees",
            p.0
        ));
    }
    if !(p.1.is_finite() && (-180.0..=180.0).contains(&p.1)) {
        return Err(format!(
            "longitude {} is not between -180 and 180 degrees",
            p.1
        ));
    }
    Ok(p)
}

/// A heading in degrees, -360 to 360.
fn parse_heading(s: &str) -> Result<f64, String> {
    let h: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a number of degrees"))?;
    if !(h.is_finite() && (-360.0..=360.0).contains(&h)) {
        return Err(format!("heading {h} is not between -360 and 360 degrees"));
    }
    Ok(h)
}

impl ExportArgs {
    pub fn run(self) -> Result<()> {
        let opts = ExportOptions {
            heading_deg: self.heading,
            ugv_axes: self.ugv_axes,
            uav_axes: self.uav_axes,
            uav_origin: (self.uav_origin.0, self.uav_origin.1),
            origin: self.origin.map(|p| (p.0, p.1)),
        };
        let plan = read_plan(&self.plan)?;
        if let (None, Some(Georef::Affine { residual_m, .. })) = (opts.origin, &plan.georef) {
            eprintln!("georeference: affine fit of the world file's control points, largest residual {residual_m:.2} m");
        }
        let body = export(&plan, self.vehicle.as_deref(), self.format.into(), &opts)?;
        match &self.out {
            Some(p) => write_file(p, &body),
            None => emit(&body),
        }
    }
}
