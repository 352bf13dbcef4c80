//! Loading a scenario file (docs/scenario.md) into a [`World`]: masks on one grid, the launch
//! point, the georeference. Every refusal names the file and the field.

use crate::error::ScenarioError;
use crate::map::georef::{fit_world_file, parse_world_file};
use crate::map::grid::{Grid, Mask};
use crate::map::polygon::{parse_polygons, rasterize, Polygon};
use agcvg_shared::{EnergyModel, Georef, Launch, Point, ScenarioFile};
use std::path::{Path, PathBuf};

/// Largest raster side accepted, pixels; beyond it a resolution is surely a typo.
const MAX_SIDE: usize = 20_000;
/// Most cells a map may have (4096 x 4096): the grid, its masks and the planner's work grow
/// with it, and a small file (a compressed PNG, a GeoJSON square at a fine resolution) must not
/// make the planner run for minutes or allocate gigabytes.
pub const MAX_CELLS: usize = 4096 * 4096;
/// Largest image file read (a mask, the backdrop), bytes.
const MAX_FILE: u64 = 256 << 20;

/// A loaded scenario: everything the planner and the validator need.
#[derive(Clone, Debug)]
pub struct World {
    /// The scenario as written.
    pub file: ScenarioFile,
    /// The scenario file's path.
    pub path: PathBuf,
    /// The raster shared by the masks.
    pub grid: Grid,
    /// `M_a`.
    pub uav_region: Mask,
    /// `M_g`.
    pub ugv_region: Mask,
    /// Where the UGV may drive.
    pub traversable: Mask,
    /// Both vehicles start here.
    pub launch: Point,
    /// Map frame to latitude/longitude, when the scenario has one.
    pub georef: Option<Georef>,
    /// Satellite backdrop for pictures.
    pub backdrop: Option<PathBuf>,
}

/// One region as read from its file, before it is put on the grid.
enum RegionSource {
    Raster(Vec<bool>, (usize, usize)),
    Polygons(Vec<Polygon>),
}

impl World {
    /// Reads and checks a scenario file.
    pub fn load(path: impl AsRef<Path>) -> Result<World, ScenarioError> {
        World::load_with(path, false)
    }

    /// [`World::load`], with files outside the scenario's folder allowed when `allow_outside`
    /// (`--allow-outside` on the command line: a scenario one trusts that names shared maps).
    pub fn load_with(path: impl AsRef<Path>, allow_outside: bool) -> Result<World, ScenarioError> {
        let path = path.as_ref();
        let text =
            super::files::read_text_limited(path, super::files::MAX_TEXT).map_err(|error| {
                ScenarioError::Read {
                    path: path.to_path_buf(),
                    field: "scenario".into(),
                    error,
                }
            })?;
        let dir = path.parent().unwrap_or(Path::new("."));
        World::parse_with(&text, path, dir, allow_outside)
    }

    /// Reads a scenario from its text; `path` names it in errors, relative paths start at `dir`
    /// (a scenario read from stdin: the working directory).
    pub fn parse(text: &str, path: &Path, dir: &Path) -> Result<World, ScenarioError> {
        World::parse_with(text, path, dir, false)
    }

    /// [`World::parse`], with files outside the scenario's folder allowed when `allow_outside`.
    pub fn parse_with(
        text: &str,
        path: &Path,
        dir: &Path,
        allow_outside: bool,
    ) -> Result<World, ScenarioError> {
        let file: ScenarioFile = toml::from_str(text).map_err(|e| ScenarioError::Toml {
            path: path.to_path_buf(),
            message: e.to_string().trim_end().to_string(),
        })?;
        World::from_file_with(file, path, dir, allow_outside)
    }

    /// Builds a world from a parsed scenario whose relative paths start at `dir`.
    pub fn from_file(file: ScenarioFile, path: &Path, dir: &Path) -> Result<World, ScenarioError> {
        World::from_file_with(file, path, dir, false)
    }

    /// [`World::from_file`], with files outside the scenario's folder allowed when
    /// `allow_outside`.
    pub fn from_file_with(
        file: ScenarioFile,
        path: &Path,
        dir: &Path,
        allow_outside: bool,
    ) -> Result<World, ScenarioError> {
        let field_err = |field: &str, problem: String| field_error(path, field, problem);
        if let Some((field, problem)) = file.number_problems().into_iter().next() {
            return Err(field_err(field, problem));
        }
        if file.name.trim().is_empty() {
            return Err(field_err("name", "must not be empty".into()));
        }
        let wgs84 = match file.map.crs.as_deref() {
            None | Some("wgs84") => true,
            Some("local") => false,
            Some(other) => {
                return Err(field_err(
                    "map.crs",
                    format!("must be \"wgs84\" or \"local\", got \"{other}\""),
                ))
            }
        };
        let world_file = match &file.map.world_file {
            Some(wf) => {
                let p = inside(path, dir, wf, "map.world_file", allow_outside)?;
                let text = read(&p, "map.world_file")?;
                Some(
                    parse_world_file(&text).map_err(|message| ScenarioError::Region {
                        path: p.clone(),
                        field: "map.world_file".into(),
                        message,
                    })?,
                )
            }
            None => None,
        };

        let mut specs: Vec<(&str, &str)> = vec![
            ("uav.region", file.uav.region.as_str()),
            ("ugv.region", file.ugv.region.as_str()),
        ];
        if let Some(t) = &file.ugv.traversable {
            specs.push(("ugv.traversable", t.as_str()));
        }
        let mut sources = Vec::new();
        for (field, rel) in &specs {
            let p = inside(path, dir, rel, field, allow_outside)?;
            let source = read_region(&p, field)?;
            sources.push((*field, p, source));
        }

        // The grid: from the first raster, else from the polygons' extent.
        let first_raster = sources.iter().find_map(|(f, p, s)| match s {
            RegionSource::Raster(_, size) => Some((*f, p.clone(), *size)),
            RegionSource::Polygons(_) => None,
        });
        let resolution = match (file.map.resolution, &world_file) {
            (Some(r), _) => Some(r),
            (None, Some(wf)) => Some(wf.resolution),
            (None, None) => None,
        };
        let mut georef = None;
        let grid = if let Some((ref_field, _, (w, h))) = &first_raster {
            let resolution = resolution.ok_or_else(|| {
                field_err(
                    "map.resolution",
                    format!("is required for the raster `{ref_field}` (or give map.world_file)"),
                )
            })?;
            if let Some(wf) = &world_file {
                georef = fit_world_file(wf, *h);
            }
            Grid {
                width: *w,
                height: *h,
                resolution,
            }
        } else {
            let resolution = resolution.unwrap_or(file.uav.footprint.min(file.ugv.footprint) / 4.0);
            // Project longitude/latitude to a tangent plane whose origin leaves a pixel of margin.
            if wgs84 {
                let (min_lon, min_lat) = sources
                    .iter()
                    .flat_map(|(_, _, s)| polygon_points(s))
                    .fold((f64::MAX, f64::MAX), |(a, b), p| (a.min(p.x), b.min(p.y)));
                let lat0 = min_lat - (resolution / 6_371_008.8).to_degrees();
                let lon0 =
                    min_lon - (resolution / (6_371_008.8 * lat0.to_radians().cos())).to_degrees();
                let g = match &world_file {
                    Some(_) => {
                        return Err(field_err(
                            "map.world_file",
                            "needs at least one raster mask to be georeferenced".into(),
                        ))
                    }
                    None => Georef::tangent(lat0, lon0, Point::new(0.0, 0.0)),
                };
                for (_, _, s) in &mut sources {
                    project(s, &g);
                }
                georef = Some(g);
            }
            let (max_x, max_y, min_x, min_y) = sources
                .iter()
                .flat_map(|(_, _, s)| polygon_points(s))
                .fold((f64::MIN, f64::MIN, f64::MAX, f64::MAX), |a, p| {
                    (a.0.max(p.x), a.1.max(p.y), a.2.min(p.x), a.3.min(p.y))
                });
            if min_x < 0.0 || min_y < 0.0 {
                return Err(field_err(
                    "map.crs",
                    format!("local coordinates must be >= 0 (the map frame starts at the bottom-left corner); found ({min_x}, {min_y})"),
                ));
            }
            // In floating point first: a coordinate of 1e300 m must not wrap a usize.
            let (w, h) = (
                (max_x / resolution).ceil() + 1.0,
                (max_y / resolution).ceil() + 1.0,
            );
            if !(w.is_finite() && h.is_finite())
                || w > MAX_SIDE as f64
                || h > MAX_SIDE as f64
                || w * h > MAX_CELLS as f64
            {
                return Err(field_err(
                    "map.resolution",
                    format!(
                        "{resolution} m over a {max_x:.0} m x {max_y:.0} m map gives {w:.0} x {h:.0} cells, more than the {MAX_CELLS} (at most {MAX_SIDE} a side) a map may have: give a coarser map.resolution"
                    ),
                ));
            }
            let (width, height) = (w as usize, h as usize);
            Grid {
                width,
                height,
                resolution,
            }
        };

        // A swath narrower than a cell cannot be planned on the grid (and a footprint of 1e-9
        // would ask for billions of lanes).
        for (field, footprint) in [
            ("uav.footprint", file.uav.footprint),
            ("ugv.footprint", file.ugv.footprint),
        ] {
            if footprint < grid.resolution {
                return Err(field_err(
                    field,
                    format!(
                        "{footprint} m is narrower than a map cell ({} m): give a finer map.resolution or a wider footprint",
                        grid.resolution
                    ),
                ));
            }
        }
        let mut masks = Vec::new();
        for (field, p, s) in sources {
            let mask = match s {
                RegionSource::Raster(bits, size) => {
                    if size != (grid.width, grid.height) {
                        let (reference, _, _) = first_raster.clone().expect("a raster exists");
                        return Err(ScenarioError::MaskSizeMismatch {
                            path: p,
                            field: field.into(),
                            reference: reference.into(),
                            expected: (grid.width, grid.height),
                            got: size,
                        });
                    }
                    Mask::from_bits(grid, bits)
                }
                RegionSource::Polygons(mut polys) => {
                    if wgs84 && first_raster.is_some() {
                        let g = georef.as_ref().ok_or_else(|| ScenarioError::Region {
                            path: p.clone(),
                            field: field.into(),
                            message: "longitude/latitude polygons on a raster need map.world_file (or crs = \"local\")".into(),
                        })?;
                        for poly in &mut polys {
                            for ring in poly {
                                for q in ring {
                                    *q = g.to_map(q.y, q.x);
                                }
                            }
                        }
                    }
                    rasterize(&polys, grid)
                }
            };
            masks.push((field, mask));
        }
        let mut masks = masks.into_iter();
        let uav_region = masks.next().expect("uav region").1;
        let ugv_region = masks.next().expect("ugv region").1;
        let traversable = masks.next().map(|m| m.1);
        let backdrop = match &file.map.image {
            Some(img) => {
                let p = inside(path, dir, img, "map.image", allow_outside)?;
                let (w, h) = image_size(&p, "map.image")?.unwrap_or((0, 0));
                if w > MAX_SIDE || h > MAX_SIDE {
                    return Err(ScenarioError::Region {
                        path: p,
                        field: "map.image".into(),
                        message: format!("{w} x {h} pixels is more than {MAX_SIDE} a side"),
                    });
                }
                Some(p)
            }
            None => None,
        };
        // The author's world files name a start point: the default launch point.
        let mut file = file;
        if let (None, Some(wf), Some(g)) = (&file.launch, &world_file, &georef) {
            if let Some((lat, lon)) = wf.start {
                let p = g.to_map(lat, lon);
                let ground = traversable.as_ref().unwrap_or(&ugv_region);
                let near = ground
                    .nearest_set(p)
                    .filter(|q| q.dist(p) <= 5.0 * grid.resolution);
                let Some(q) = near else {
                    return Err(field_err(
                        "map.world_file",
                        format!(
                            "Start Point ({lat}, {lon}) is at ({:.1}, {:.1}) m, not on or next to ground the UGV may drive on",
                            p.x, p.y
                        ),
                    ));
                };
                file.launch = Some(Launch { x: q.x, y: q.y });
            }
        }
        let mut world = World::from_masks(file, path, uav_region, ugv_region, traversable)?;
        world.georef = georef;
        world.backdrop = backdrop;
        Ok(world)
    }

    /// Builds a world from masks already on one grid (the scenario's region fields are then
    /// only names); runs the same checks as [`World::load`] on regions, launch and reachability.
    pub fn from_masks(
        file: ScenarioFile,
        path: &Path,
        uav_region: Mask,
        ugv_region: Mask,
        traversable: Option<Mask>,
    ) -> Result<World, ScenarioError> {
        let field_err = |field: &str, problem: String| field_error(path, field, problem);
        if let Some((field, problem)) = file.number_problems().into_iter().next() {
            return Err(field_err(field, problem));
        }
        EnergyModel::from_scenario(&file)
            .flight_budget()
            .map_err(|e| ScenarioError::BatteryTooSmall {
                path: path.to_path_buf(),
                message: e.to_string(),
            })?;
        let grid = uav_region.grid;
        let traversable = traversable.unwrap_or_else(|| ugv_region.clone());
        for (field, m) in [
            ("ugv.region", &ugv_region),
            ("ugv.traversable", &traversable),
        ] {
            if m.grid != grid {
                return Err(ScenarioError::MaskSizeMismatch {
                    path: path.to_path_buf(),
                    field: field.into(),
                    reference: "uav.region".into(),
                    expected: (grid.width, grid.height),
                    got: (m.grid.width, m.grid.height),
                });
            }
        }
        for (field, m) in [("uav.region", &uav_region), ("ugv.region", &ugv_region)] {
            if m.count() == 0 {
                return Err(ScenarioError::EmptyRegion {
                    path: path.to_path_buf(),
                    field: field.into(),
                });
            }
        }
        let ugv_work = ugv_region.and(&traversable);
        if ugv_work.count() == 0 {
            return Err(field_err(
                "ugv.traversable",
                "has no pixel in common with ugv.region".into(),
            ));
        }
        let launch = match file.launch {
            Some(l) => {
                let p = Point::new(l.x, l.y);
                if !traversable.contains(p) {
                    return Err(field_err(
                        "launch",
                        format!(
                            "({}, {}) is not on traversable ground for the UGV",
                            l.x, l.y
                        ),
                    ));
                }
                p
            }
            None => default_launch(&ugv_work),
        };
        let (li, lj) = grid.pixel_of(launch).expect("launch is inside the raster");
        let reach = traversable.component_of(li, lj);
        let mut unreachable = 0;
        let mut example = None;
        for j in 0..grid.height {
            for i in 0..grid.width {
                if ugv_work.get(i, j) && !reach.get(i, j) {
                    unreachable += 1;
                    example.get_or_insert(grid.center(i, j));
                }
            }
        }
        if let Some(example) = example {
            return Err(ScenarioError::Unreachable {
                path: path.to_path_buf(),
                pixels: unreachable,
                example,
            });
        }
        Ok(World {
            file,
            path: path.to_path_buf(),
            grid,
            uav_region,
            ugv_region,
            traversable,
            launch,
            georef: None,
            backdrop: None,
        })
    }

    /// The model's numbers for this scenario (the vehicles' real battery: what the validator
    /// checks).
    pub fn model(&self) -> EnergyModel {
        EnergyModel::from_scenario(&self.file)
    }

    /// Sets `[uav] reserve` (seconds of battery the plan keeps back), as the command line asks.
    pub fn set_reserve(&mut self, reserve: f64) -> Result<(), String> {
        if !(reserve.is_finite() && reserve >= 0.0 && reserve < self.file.uav.battery) {
            return Err(format!(
                "must be zero or more and less than uav.battery = {} s, got {reserve}",
                self.file.uav.battery
            ));
        }
        self.file.uav.reserve = (reserve > 0.0).then_some(reserve);
        Ok(())
    }

    /// The numbers the planner plans with: the battery less `[uav] reserve`.
    pub fn planning_model(&self) -> EnergyModel {
        EnergyModel::planning(&self.file)
    }

    /// Gaps in `M_a` narrower than this are flown across (`[uav] min_hole`, default twice the
    /// footprint: measured on the real-like suite, it beats one footprint), metres.
    pub fn min_hole(&self) -> f64 {
        self.file
            .uav
            .min_hole
            .unwrap_or(2.0 * self.file.uav.footprint)
    }

    /// What the UAV's lanes sweep: `M_a` with its gaps narrower than [`World::min_hole`] closed.
    pub fn uav_sweep_region(&self) -> Mask {
        crate::map::morphology::close(&self.uav_region, self.min_hole() / 2.0)
    }

    /// The part of `M_g` the UGV can drive on: what its lanes cover.
    pub fn ugv_work(&self) -> Mask {
        self.ugv_region.and(&self.traversable)
    }
}

fn field_error(path: &Path, field: &str, problem: String) -> ScenarioError {
    ScenarioError::Field {
        path: path.to_path_buf(),
        field: field.to_string(),
        problem,
    }
}

/// `rel` resolved in the scenario's folder `dir`, refused when it is absolute or leads out of
/// the folder (by `..` or a symbolic link): a scenario names only its own files, unless
/// `allow_outside`.
fn inside(
    scenario: &Path,
    dir: &Path,
    rel: &str,
    field: &str,
    allow_outside: bool,
) -> Result<PathBuf, ScenarioError> {
    let out = || {
        field_error(
            scenario,
            field,
            format!("`{rel}` must name a file inside the scenario's folder (no absolute path, no way out by `..` or a link; --allow-outside lifts this for a scenario you trust)"),
        )
    };
    let r = Path::new(rel);
    if allow_outside {
        return Ok(dir.join(r));
    }
    if r.is_absolute() || r.has_root() {
        return Err(out());
    }
    let mut depth = 0i32;
    for c in r.components() {
        match c {
            std::path::Component::ParentDir => depth -= 1,
            std::path::Component::Normal(_) => depth += 1,
            _ => {}
        }
        if depth < 0 {
            return Err(out());
        }
    }
    let p = dir.join(r);
    // A link may point out of the folder: compare where both really are.
    if let (Ok(real), Ok(base)) = (p.canonicalize(), dir.canonicalize()) {
        if !real.starts_with(&base) {
            return Err(out());
        }
    }
    Ok(p)
}

/// An image file's size in pixels, from its header alone (none for a JPEG, which this build
/// does not decode); only PNG and JPEG, at most `MAX_FILE` bytes.
fn image_size(p: &Path, field: &str) -> Result<Option<(usize, usize)>, ScenarioError> {
    let region_err = |message: String| ScenarioError::Region {
        path: p.to_path_buf(),
        field: field.into(),
        message,
    };
    let read_err = |error| ScenarioError::Read {
        path: p.to_path_buf(),
        field: field.into(),
        error,
    };
    let meta = std::fs::metadata(p).map_err(read_err)?;
    if !meta.is_file() {
        return Err(region_err(
            "not a regular file (a folder, a FIFO or a device): a mask is a PNG file".into(),
        ));
    }
    let len = meta.len();
    if len > MAX_FILE {
        return Err(region_err(format!(
            "{len} bytes is more than the {MAX_FILE} an image may have"
        )));
    }
    let reader = image::ImageReader::open(p)
        .map_err(read_err)?
        .with_guessed_format()
        .map_err(read_err)?;
    match reader.format() {
        Some(image::ImageFormat::Png) => {}
        Some(image::ImageFormat::Jpeg) => return Ok(None),
        other => {
            return Err(region_err(format!(
                "must be a PNG or JPEG image, but its content is {}",
                other.map_or("not an image format this reads".to_string(), |f| format!(
                    "{f:?}"
                ))
            )))
        }
    }
    let (w, h) = reader
        .into_dimensions()
        .map_err(|e| region_err(format!("not a readable image: {e}")))?;
    Ok(Some((w as usize, h as usize)))
}

fn read(p: &Path, field: &str) -> Result<String, ScenarioError> {
    super::files::read_text_limited(p, super::files::MAX_TEXT).map_err(|error| {
        ScenarioError::Read {
            path: p.to_path_buf(),
            field: field.into(),
            error,
        }
    })
}

fn read_region(p: &Path, field: &str) -> Result<RegionSource, ScenarioError> {
    let region_err = |message: String| ScenarioError::Region {
        path: p.to_path_buf(),
        field: field.into(),
        message,
    };
    let ext = p
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    if matches!(ext.as_deref(), Some("geojson") | Some("json")) {
        let text = read(p, field)?;
        return parse_polygons(&text)
            .map(RegionSource::Polygons)
            .map_err(region_err);
    }
    // The size from the header first: a small file may hold a huge picture.
    let Some((w, h)) = image_size(p, field)? else {
        return Err(region_err(
            "a JPEG cannot be a mask: give a PNG (masks are exact, one bit a pixel)".into(),
        ));
    };
    if w == 0 || h == 0 || w > MAX_SIDE || h > MAX_SIDE || w * h > MAX_CELLS {
        return Err(region_err(format!(
            "{w} x {h} pixels is outside what a mask may be (1 to {MAX_SIDE} a side, at most {MAX_CELLS} pixels)"
        )));
    }
    let bytes = super::files::read_limited(p, MAX_FILE).map_err(|error| ScenarioError::Read {
        path: p.to_path_buf(),
        field: field.into(),
        error,
    })?;
    let img = image::load_from_memory(&bytes)
        .map_err(|e| region_err(format!("not a readable image: {e}")))?
        .to_rgba8();
    let mut bits = vec![false; w * h];
    for (col, row, px) in img.enumerate_pixels() {
        // Any colour channel above 127 marks the pixel; alpha is ignored.
        let set = px.0[..3].iter().any(|c| *c > 127);
        bits[(h - 1 - row as usize) * w + col as usize] = set;
    }
    Ok(RegionSource::Raster(bits, (w, h)))
}

fn polygon_points(s: &RegionSource) -> Vec<Point> {
    match s {
        RegionSource::Polygons(polys) => polys.iter().flatten().flatten().copied().collect(),
        RegionSource::Raster(..) => Vec::new(),
    }
}

fn project(s: &mut RegionSource, g: &Georef) {
    if let RegionSource::Polygons(polys) = s {
        for q in polys.iter_mut().flatten().flatten() {
            *q = g.to_map(q.y, q.x);
        }
    }
}

/// The work pixel nearest the bottom-left corner, a deterministic default launch point.
fn default_launch(work: &Mask) -> Point {
    let g = work.grid;
    let mut best = (usize::MAX, 0, 0);
    for j in 0..g.height {
        for i in 0..g.width {
            if work.get(i, j) && i + j < best.0 {
                best = (i + j, i, j);
            }
        }
    }
    g.center(best.1, best.2)
}
