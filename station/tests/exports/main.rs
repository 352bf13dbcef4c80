//! Every export format read back: WPL by a parser that follows the published `QGC WPL 110`
//! format, the `.plan` by its documented fields, goals, GeoJSON and CSV; latitude/longitude round
//! trips within a centimetre.

#[path = "../common/mod.rs"]
mod common;
mod fence;
mod others;
mod waypoints;

use agcvg_planner::{
    export, plan, sorties, Export, ExportError, ExportFormat, ExportOptions, FramePreset, Method,
    World,
};
use agcvg_shared::{Georef, Plan, Point};
use agcvg_shared::{Mode, RendezvousStyle};
use std::path::PathBuf;
use std::process::Command;

fn scenario(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(name)
        .join("scenario.toml")
}

fn planned(name: &str) -> Plan {
    plan(&World::load(scenario(name)).unwrap(), Method::Agcvg).unwrap()
}

/// A format that writes one file.
fn one(p: &Plan, id: Option<&str>, format: ExportFormat, opts: &ExportOptions) -> String {
    match export(p, id, format, opts).unwrap() {
        Export::File(s) => s,
        Export::Sorties(_) => panic!("{format:?} of {id:?}: one file per sortie"),
    }
}

/// A land-style flight mission: one file per sortie.
fn per_sortie(p: &Plan, format: ExportFormat, opts: &ExportOptions) -> Vec<String> {
    match export(p, Some("uav1"), format, opts).unwrap() {
        Export::Sorties(v) => v,
        Export::File(_) => panic!("{format:?}: one file for a land-style mission"),
    }
}
