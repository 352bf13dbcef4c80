//! `export`: a plan in a vehicle's or a ground tool's own format.

use super::{check_outputs, emit, read_plan, write_file};
use agcvg_planner::{
    export, Axes, Export, ExportFormat, ExportOptions, Firmware, FramePreset, UavOrigin,
};
use agcvg_shared::Georef;
use agcvg_station::is_stdio;
use anyhow::{bail, Context, Result};
use clap::ValueEnum;
use std::path::{Path, PathBuf};
use std::str::FromStr;

/// Write a plan for a vehicle's own stack or a ground tool.
///
/// Formats:
/// - wpl: MAVLink `QGC WPL 110` (`.waypoints`, as QGroundControl and pymavlink read it). After
///   each take-off a DO_CHANGE_SPEED to the planned speed; every planned wait for the UGV a
///   NAV_LOITER_TIME of the planned time; altitudes relative to home from `[uav] altitude`.
///   With `rendezvous = "land"` (one take-off per sortie; autopilots accept a take-off only as
///   the first item and disarm after landing) one mission per sortie: --out DIR writes
///   `<vehicle>-sortie-01.waypoints`, ... (or pick one with --sortie K). With `rendezvous =
///   "hover"` one mission: descent over the UGV, timed hold, waypoints at the UGV's speed while
///   it carries the UAV on, climb.
/// - qgc-plan: the same missions as QGroundControl `.plan` files (`--firmware` sets
///   `firmwareType`).
/// - goals: the paper's field-stack CSV, metres from the vehicle's start: UGV rows `id, x, y, wp`
///   or `id, x, y, rv, N` (N the UAV's number), UAV rows `id, x, y, wp|rv`. Frames REP-103 by
///   default (UGV odom: x forward, y left; UAV ENU: x east, y north).
/// - geojson: both tracks and the rendezvous, longitude/latitude.
/// - csv: `t,x,y,mode` per track point, map frame.
///
/// Latitude/longitude come from the scenario's world file or GeoJSON, or from --origin.
/// `-` reads the plan from stdin; --out - (or no --out) writes to stdout.
#[derive(clap::Args)]
pub struct ExportArgs {
    /// The plan file (JSON); `-` for stdin.
    plan: PathBuf,
    /// Vehicle id (`uav1`, `ugv1`, ...); geojson always writes both.
    #[arg(long)]
    vehicle: Option<String>,
    /// The format.
    #[arg(long, value_enum)]
    format: FormatArg,
    /// Output file (`-` or absent: stdout); a directory for a land-style flight mission of
    /// several sorties (one file per sortie; created if missing).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Land-style flight missions: write only sortie K (1 is the first) to --out or stdout.
    #[arg(long, value_name = "K")]
    sortie: Option<usize>,
    /// Latitude,longitude of the launch point (degrees; latitude -90 to 90, longitude -180 to
    /// 180), for plans without a georeference.
    #[arg(long, value_name = "LAT,LON", allow_hyphen_values = true, value_parser = parse_origin)]
    origin: Option<Pair>,
    /// Launch heading: where the vehicles' fronts point, degrees clockwise from north (-360 to
    /// 360; default 0). It turns the vehicles' own frames, which only `--format goals` writes;
    /// the latitude/longitude formats place the map's x east and y north at --origin (as the
    /// agent does), and are refused a heading that would change nothing in them.
    #[arg(long, allow_hyphen_values = true, value_parser = parse_heading)]
    heading: Option<f64>,
    /// Goal frames: rep103 (UGV odom x forward, y left; UAV ENU x east, y north; each from its
    /// own start) or paper (the frames the paper's text gives: UGV x left, y forward; UAV x
    /// forward, y right, its origin 1 m ahead of the UGV's).
    #[arg(long, value_enum, default_value = "rep103")]
    frames: FramesArg,
    /// Axes of the UGV frame, X,Y (forward, back, left, right, east, west, north, south);
    /// overrides --frames.
    #[arg(long)]
    ugv_axes: Option<Axes>,
    /// Axes of the UAV frame, X,Y; overrides --frames.
    #[arg(long)]
    uav_axes: Option<Axes>,
    /// Origin of the UAV frame in the UGV frame, X,Y metres; overrides --frames.
    #[arg(long, allow_hyphen_values = true)]
    uav_origin: Option<Pair>,
    /// Goals: metres taken off every UGV y, for a stack that adds them to what it reads (the
    /// paper's stack adds 3).
    #[arg(
        long,
        value_name = "M",
        default_value_t = 0.0,
        allow_hyphen_values = true
    )]
    ugv_y_bias: f64,
    /// Goals: the UAV's number on the UGV's rv rows (default: the UAV id's trailing digits).
    #[arg(long, value_name = "N")]
    uav_number: Option<u32>,
    /// qgc-plan: the autopilot (`firmwareType`).
    #[arg(long, value_enum, default_value = "px4")]
    firmware: FirmwareArg,
    /// wpl and qgc-plan: altitudes above mean sea level, the launch point at M metres AMSL
    /// (MAV_FRAME_GLOBAL; the `.plan`'s altitude mode AMSL). Without it altitudes are relative
    /// to home (MAV_FRAME_GLOBAL_RELATIVE_ALT), home's own altitude 0.
    #[arg(long, value_name = "M", allow_hyphen_values = true, value_parser = parse_amsl)]
    home_amsl: Option<f64>,
    /// qgc-plan: the inclusion geofence lies this many metres beyond the convex hull of both
    /// tracks (0 or more; default 5).
    #[arg(long, value_name = "M", value_parser = parse_margin)]
    fence_margin: Option<f64>,
    /// Keep the UAV's lane ends inside its region: every coverage point of the UAV that lies
    /// outside the UAV region of SCENARIO (the plan's scenario file) moves onto the nearest
    /// point of it (a pixel centre within 50 m); says how many moved and how far. Lanes
    /// otherwise overhang the edge by up to the footprint's reach, sweeping it from beyond.
    #[arg(long, value_name = "SCENARIO")]
    inside: Option<std::path::PathBuf>,
}

/// An altitude above mean sea level, metres: -500 (the Dead Sea's shore is -430) to 9000.
fn parse_amsl(s: &str) -> Result<f64, String> {
    let h: f64 = s
        .parse()
        .map_err(|_| format!("`{s}` is not a number of metres"))?;
    if !(-500.0..=9000.0).contains(&h) {
        return Err(format!(
            "{h} m is not an altitude of the Earth's surface (-500 to 9000 m AMSL)"
        ));
    }
    Ok(h)
}

/// A fence margin, metres: 0 to 10 km.
fn parse_margin(s: &str) -> Result<f64, String> {
    let m: f64 = s
        .parse()
        .map_err(|_| format!("`{s}` is not a number of metres"))?;
    if !(0.0..=10_000.0).contains(&m) {
        return Err(format!("a fence margin is 0 to 10000 m, not {m}"));
    }
    Ok(m)
}

/// Named goal frames on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum FramesArg {
    /// ROS REP-103 (what the field stack's code uses).
    Rep103,
    /// The paper's text.
    Paper,
}

/// An autopilot on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum FirmwareArg {
    /// PX4.
    Px4,
    /// ArduPilot.
    Ardupilot,
    /// Generic MAVLink.
    Generic,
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
    fn options(&self) -> Result<ExportOptions> {
        // Before, `--heading 90` with wpl, qgc-plan or geojson wrote the very file 0 did.
        if let (Some(h), false) = (self.heading, self.format == FormatArg::Goals) {
            bail!(
                "--heading {h}: a heading turns the vehicles' own frames, which only `--format goals` writes; `{}` is in latitude/longitude (the map's x east and y north at the launch point, as the agent flies it) or map metres, and a heading would change nothing in it: drop --heading",
                self.format
                    .to_possible_value()
                    .map_or("this format".into(), |v| v.get_name().to_string())
            );
        }
        if !self.ugv_y_bias.is_finite() {
            bail!(
                "--ugv-y-bias must be a number of metres, got {}",
                self.ugv_y_bias
            );
        }
        let flight = matches!(self.format, FormatArg::Wpl | FormatArg::QgcPlan);
        if let (Some(_), false) = (self.home_amsl, flight) {
            bail!("--home-amsl sets a flight mission's altitudes: it applies to --format wpl and qgc-plan only");
        }
        if let (Some(_), false) = (self.fence_margin, self.format == FormatArg::QgcPlan) {
            bail!("--fence-margin sets a `.plan`'s geofence: it applies to --format qgc-plan only");
        }
        let mut frames = match self.frames {
            FramesArg::Rep103 => FramePreset::Rep103,
            FramesArg::Paper => FramePreset::Paper,
        }
        .frames();
        if let Some(a) = self.ugv_axes {
            frames.ugv_axes = a;
        }
        if let Some(a) = self.uav_axes {
            frames.uav_axes = a;
        }
        if let Some(p) = self.uav_origin {
            frames.uav_origin = UavOrigin::InUgvFrame(p.0, p.1);
        }
        Ok(ExportOptions {
            heading_deg: self.heading.unwrap_or(0.0),
            frames,
            ugv_y_bias: self.ugv_y_bias,
            uav_number: self.uav_number,
            origin: self.origin.map(|p| (p.0, p.1)),
            firmware: match self.firmware {
                FirmwareArg::Px4 => Firmware::Px4,
                FirmwareArg::Ardupilot => Firmware::ArduPilot,
                FirmwareArg::Generic => Firmware::Generic,
            },
            home_amsl: self.home_amsl,
            fence_margin: self
                .fence_margin
                .unwrap_or(agcvg_planner::DEFAULT_FENCE_MARGIN),
        })
    }

    pub fn run(self) -> Result<()> {
        let opts = self.options()?;
        // A file (with an extension) must be writable; a folder of sortie files must not be
        // a symbolic link either.
        if let Some(out) = self.out.as_deref().filter(|p| !is_stdio(p)) {
            if out.extension().is_some() {
                check_outputs(&[("--out", Some(out))])?;
            } else if std::fs::symlink_metadata(out).is_ok_and(|m| m.file_type().is_symlink()) {
                bail!(
                    "--out {}: is a symbolic link: an output is never written through one",
                    out.display()
                );
            }
        }
        let mut plan = read_plan(&self.plan)?;
        if let Some(sc) = &self.inside {
            let world = agcvg_station::load_world(sc, None)?;
            if world.file.name != plan.scenario {
                eprintln!(
                    "warning: --inside {}: it is scenario `{}`, the plan names `{}`",
                    sc.display(),
                    world.file.name,
                    plan.scenario
                );
            }
            let (inside, moved) = agcvg_planner::keep_inside(&plan, &world.uav_region);
            eprintln!(
                "--inside: {} coverage points moved onto the UAV region (the farthest {:.2} m){}",
                moved.points,
                moved.farthest_m,
                match moved.left {
                    0 => String::new(),
                    n => format!(
                        "; {n} left where they are (no region pixel within {} m)",
                        agcvg_planner::INSIDE_SEARCH_M
                    ),
                }
            );
            plan = inside;
        }
        let latlon = matches!(
            self.format,
            FormatArg::Wpl | FormatArg::QgcPlan | FormatArg::Geojson
        );
        if let (true, None, Some(Georef::Affine { residual_m, .. })) =
            (latlon, opts.origin, &plan.georef)
        {
            eprintln!("georeference: affine fit of the world file's control points, largest residual {residual_m:.2} m");
        }
        let format: ExportFormat = self.format.into();
        let written = export(&plan, self.vehicle.as_deref(), format, &opts)?;
        let ext = match self.format {
            FormatArg::Wpl => "waypoints",
            _ => "plan",
        };
        if let Some(p) = self.out.as_deref().filter(|p| !is_stdio(p)) {
            warn_extension(self.format, p);
        }
        match written {
            Export::File(body) => {
                if self.sortie.is_some() {
                    bail!("--sortie is for land-style flight missions (wpl, qgc-plan with rendezvous = \"land\")");
                }
                self.write(&body)
            }
            Export::Sorties(files) => {
                let n = files.len();
                if let Some(k) = self.sortie {
                    let Some(body) = k.checked_sub(1).and_then(|i| files.get(i)) else {
                        bail!("--sortie {k}: the mission has sorties 1 to {n}");
                    };
                    return self.write(body);
                }
                if n == 1 && self.out.as_deref().is_none_or(|p| p.extension().is_some()) {
                    return self.write(&files[0]);
                }
                let Some(dir) = self
                    .out
                    .as_deref()
                    .filter(|p| !is_stdio(p) && p.extension().is_none())
                else {
                    bail!("a land-style mission of {n} sorties is one file per sortie (an autopilot takes off only as a mission's first item): give --out DIR, or --sortie K for one of them");
                };
                std::fs::create_dir_all(dir)
                    .with_context(|| format!("{}: cannot create the directory", dir.display()))?;
                let id = self.vehicle.as_deref().unwrap_or("uav");
                for (k, body) in files.iter().enumerate() {
                    write_file(&dir.join(format!("{id}-sortie-{:02}.{ext}", k + 1)), body)?;
                }
                remove_stale_sorties(dir, id, ext, n)?;
                eprintln!(
                    "{}: {n} sorties, {id}-sortie-01.{ext} to {id}-sortie-{n:02}.{ext}",
                    dir.display()
                );
                Ok(())
            }
        }
    }

    /// Writes a one-file export to --out (stdout without it). A folder (a path ending in `/`,
    /// or one that exists) is refused as such, and so is a file whose folder does not exist;
    /// before, both said "Is a directory".
    fn write(&self, body: &str) -> Result<()> {
        match &self.out {
            Some(p) => {
                if p.as_os_str().to_string_lossy().ends_with('/') {
                    bail!(
                        "--out {}: names a folder, and this export is one file: give a file name",
                        p.display()
                    );
                }
                check_outputs(&[("--out", Some(p))])?;
                write_file(p, body)
            }
            None => emit(body),
        }
    }
}

/// Removes the sortie files of an earlier export to `dir` beyond this one's `n` (its
/// `ID-sortie-NN.EXT` with NN above `n`), and says which: a folder that held an earlier plan's
/// sorties 31 to 46 beside this plan's 30 would fly them. Nothing else in the folder is
/// touched.
fn remove_stale_sorties(dir: &Path, id: &str, ext: &str, n: usize) -> Result<()> {
    let prefix = format!("{id}-sortie-");
    let suffix = format!(".{ext}");
    let mut stale: Vec<(usize, std::path::PathBuf)> = Vec::new();
    let entries =
        std::fs::read_dir(dir).with_context(|| format!("{}: cannot list", dir.display()))?;
    for e in entries.flatten() {
        let name = e.file_name();
        let Some(k) = name
            .to_str()
            .and_then(|s| s.strip_prefix(&prefix))
            .and_then(|s| s.strip_suffix(&suffix))
            .filter(|k| k.len() >= 2 && k.bytes().all(|b| b.is_ascii_digit()))
            .and_then(|k| k.parse::<usize>().ok())
        else {
            continue;
        };
        if k > n && e.file_type().is_ok_and(|t| t.is_file()) {
            stale.push((k, e.path()));
        }
    }
    if stale.is_empty() {
        return Ok(());
    }
    stale.sort();
    for (_, p) in &stale {
        std::fs::remove_file(p)
            .with_context(|| format!("{}: cannot remove a stale sortie file", p.display()))?;
    }
    let (first, last) = (stale[0].0, stale[stale.len() - 1].0);
    eprintln!(
        "{}: removed {} sortie files of an earlier export ({prefix}{first:02}{suffix} to {prefix}{last:02}{suffix}): this plan has {n}",
        dir.display(),
        stale.len()
    );
    Ok(())
}

/// QGroundControl opens a plain WPL only as `.waypoints` or `.txt`, and a `.plan` as `.plan`.
fn warn_extension(format: FormatArg, path: &Path) {
    let ext = path.extension().and_then(|e| e.to_str());
    let fine = match format {
        FormatArg::Wpl => matches!(ext, Some("waypoints" | "txt") | None),
        FormatArg::QgcPlan => matches!(ext, Some("plan") | None),
        _ => true,
    };
    if !fine {
        eprintln!(
            "warning: {}: QGroundControl opens this format only as {}",
            path.display(),
            if format == FormatArg::Wpl {
                ".waypoints or .txt"
            } else {
                ".plan"
            }
        );
    }
}
