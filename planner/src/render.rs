//! SVG pictures of plans: the regions (over the satellite backdrop when there is one), the
//! UGV's path, each sortie of the UAV in its own colour (transits dashed), numbered rendezvous,
//! the launch point, and the plan's headline numbers.

use crate::map::world::World;
use agcvg_shared::{Mode, Plan, TrackPoint, VehicleKind};
use base64::Engine;
use std::fmt::Write;

/// Largest side of the embedded raster layers, pixels.
const LAYER_SIDE: usize = 1200;
/// Width of the drawing, SVG units.
const WIDTH: f64 = 1000.0;

/// Sortie colours, cycled.
const PALETTE: [&str; 8] = [
    "#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#17becf", "#e377c2", "#bcbd22", "#8c564b",
];

/// The SVG of one plan over its world; `title` heads the picture.
pub fn render_svg(world: &World, plan: &Plan, title: &str) -> String {
    render_panels(world, &[(title, plan)])
}

/// Several plans of one world side by side (for instance planned and executed).
pub fn render_panels(world: &World, panels: &[(&str, &Plan)]) -> String {
    let (w_m, h_m) = world.grid.extent();
    let scale = WIDTH / w_m;
    let panel_h = h_m * scale;
    let header = 70.0;
    let total_w = WIDTH * panels.len() as f64 + 20.0 * (panels.len() as f64 - 1.0);
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" xmlns:xlink="http://www.w3.org/1999/xlink" width="{total_w:.0}" height="{:.0}" viewBox="0 0 {total_w:.0} {:.0}" font-family="sans-serif">"#,
        panel_h + header,
        panel_h + header
    );
    let layer = layer_png(world);
    for (k, (title, plan)) in panels.iter().enumerate() {
        let ox = k as f64 * (WIDTH + 20.0);
        let _ = writeln!(s, r#"<g transform="translate({ox:.1},{header})">"#);
        let _ = writeln!(
            s,
            r#"<rect width="{WIDTH}" height="{panel_h:.1}" fill="white" stroke="black"/>"#
        );
        if let Some(b) = &world.backdrop {
            if let Ok(bytes) = std::fs::read(b) {
                let mime = if b.extension().is_some_and(|e| e == "png") {
                    "png"
                } else {
                    "jpeg"
                };
                let _ = writeln!(
                    s,
                    r#"<image width="{WIDTH}" height="{panel_h:.1}" preserveAspectRatio="none" href="data:image/{mime};base64,{}"/>"#,
                    base64::engine::general_purpose::STANDARD.encode(bytes)
                );
            }
        }
        let _ = writeln!(
            s,
            r#"<image width="{WIDTH}" height="{panel_h:.1}" preserveAspectRatio="none" style="image-rendering:pixelated" href="data:image/png;base64,{layer}"/>"#
        );
        let xy = |p: &TrackPoint| (p.x * scale, panel_h - p.y * scale);
        let stroke = 1.5;
        if let Some(ugv) = plan.vehicle(VehicleKind::Ugv) {
            polyline(
                &mut s,
                &ugv.track,
                &xy,
                |_| true,
                "#ff7f0e",
                stroke * 1.2,
                None,
            );
        }
        if let Some(uav) = plan.vehicle(VehicleKind::Uav) {
            for (n, sortie) in sorties(&uav.track).iter().enumerate() {
                let c = PALETTE[n % PALETTE.len()];
                polyline(&mut s, sortie, &xy, |m| m == Mode::Cover, c, stroke, None);
                polyline(
                    &mut s,
                    sortie,
                    &xy,
                    |m| m == Mode::Fly,
                    c,
                    stroke,
                    Some("6,4"),
                );
            }
        }
        for r in &plan.rendezvous {
            let (x, y) = (r.x * scale, panel_h - r.y * scale);
            let _ = writeln!(
                s,
                r#"<circle cx="{x:.1}" cy="{y:.1}" r="8" fill="white" stroke="black"/><text x="{x:.1}" y="{:.1}" font-size="9" text-anchor="middle">{}</text>"#,
                y + 3.0,
                r.index + 1
            );
        }
        let l = &plan.params.launch;
        let (lx, ly) = (l.x * scale, panel_h - l.y * scale);
        let _ = writeln!(
            s,
            r#"<path d="M {lx:.1} {:.1} L {:.1} {:.1} L {:.1} {:.1} Z" fill="black"><title>launch</title></path>"#,
            ly - 9.0,
            lx - 8.0,
            ly + 6.0,
            lx + 8.0,
            ly + 6.0
        );
        let m = &plan.metrics;
        let _ = writeln!(s, "</g>");
        let _ = writeln!(
            s,
            r#"<text x="{ox:.1}" y="22" font-size="18">{}</text>"#,
            escape(title)
        );
        let _ = writeln!(
            s,
            r#"<text x="{ox:.1}" y="44" font-size="13">{} / {}: overhead {:.2}%, makespan {:.0} s, {} sorties, max airborne {:.0} s of {:.0} s</text>"#,
            escape(&plan.scenario),
            escape(&plan.method),
            m.overhead * 100.0,
            m.makespan,
            m.sorties,
            m.max_airborne,
            plan.params.uav.battery
        );
        let _ = writeln!(
            s,
            r#"<text x="{ox:.1}" y="62" font-size="11" fill="dimgray">UGV path orange; UAV sorties in colours (dashed: transit to and from the UGV); circles: rendezvous; triangle: launch. Coverage UAV {:.2}%, UGV {:.2}%</text>"#,
            m.uav_coverage * 100.0,
            m.ugv_coverage * 100.0
        );
    }
    s.push_str("</svg>\n");
    s
}

/// The UAV track cut into sorties (airborne runs, each ending with its landing even when the
/// next take-off follows at once, as in plan files written without a docked point between).
fn sorties(track: &[TrackPoint]) -> Vec<Vec<TrackPoint>> {
    let mut out: Vec<Vec<TrackPoint>> = Vec::new();
    let mut cur: Vec<TrackPoint> = Vec::new();
    for p in track {
        let landed = cur.last().is_some_and(|l| l.mode == Mode::Landing);
        if landed {
            cur.push(*p);
            out.push(std::mem::take(&mut cur));
            if p.mode.airborne() {
                cur.push(*p);
            }
        } else if p.mode.airborne() {
            cur.push(*p);
        } else if !cur.is_empty() {
            cur.push(*p);
            out.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

fn polyline(
    s: &mut String,
    track: &[TrackPoint],
    xy: &dyn Fn(&TrackPoint) -> (f64, f64),
    keep: impl Fn(Mode) -> bool,
    colour: &str,
    width: f64,
    dash: Option<&str>,
) {
    let mut d = String::new();
    let mut pen_down = false;
    for w in track.windows(2) {
        if !keep(w[0].mode) || w[0].pos().dist(w[1].pos()) == 0.0 {
            pen_down = false;
            continue;
        }
        let (x0, y0) = xy(&w[0]);
        let (x1, y1) = xy(&w[1]);
        if !pen_down {
            let _ = write!(d, "M{x0:.1} {y0:.1}");
            pen_down = true;
        }
        let _ = write!(d, "L{x1:.1} {y1:.1}");
    }
    if d.is_empty() {
        return;
    }
    let dash = dash
        .map(|x| format!(r#" stroke-dasharray="{x}""#))
        .unwrap_or_default();
    let _ = writeln!(
        s,
        r#"<path d="{d}" fill="none" stroke="{colour}" stroke-width="{width:.2}" stroke-linejoin="round"{dash}/>"#
    );
}

/// The regions as one translucent RGBA layer, base64 PNG: UAV region blue, UGV region orange,
/// ground the UGV cannot drive on grey.
fn layer_png(world: &World) -> String {
    let g = world.grid;
    let step = g.width.max(g.height).div_ceil(LAYER_SIDE).max(1);
    let (w, h) = (g.width.div_ceil(step), g.height.div_ceil(step));
    let mut img = image::RgbaImage::new(w as u32, h as u32);
    for y in 0..h {
        for x in 0..w {
            let (i, j) = (x * step, g.height - 1 - (y * step).min(g.height - 1));
            let a = world.uav_region.get(i, j);
            let b = world.ugv_region.get(i, j);
            let t = world.traversable.get(i, j);
            let px = match (a, b) {
                (true, true) => [150, 110, 200, 110],
                (true, false) => [80, 140, 230, 90],
                (false, true) => [250, 170, 80, 100],
                (false, false) if !t => [60, 60, 60, 70],
                _ => [200, 200, 200, 40],
            };
            img.put_pixel(x as u32, y as u32, image::Rgba(px));
        }
    }
    let mut bytes = Vec::new();
    let _ = img.write_to(
        &mut std::io::Cursor::new(&mut bytes),
        image::ImageFormat::Png,
    );
    base64::engine::general_purpose::STANDARD.encode(bytes)
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pt(t: f64, mode: Mode) -> TrackPoint {
        TrackPoint {
            t,
            x: t,
            y: 0.0,
            mode,
        }
    }

    #[test]
    fn a_landing_then_take_off_at_once_is_two_sorties() {
        let track = [
            pt(0.0, Mode::Takeoff),
            pt(1.0, Mode::Cover),
            pt(2.0, Mode::Landing),
            pt(3.0, Mode::Takeoff),
            pt(4.0, Mode::Fly),
            pt(5.0, Mode::Landing),
            pt(6.0, Mode::Docked),
        ];
        assert_eq!(sorties(&track).len(), 2);
        // With a docked point in between, as the planner now writes.
        let mut with_dock = track.to_vec();
        with_dock.insert(3, pt(3.0, Mode::Docked));
        assert_eq!(sorties(&with_dock).len(), 2);
    }
}
