//! The map: a scenario file loaded into masks on one grid (`world`), from PNG masks
//! (`grid`), GeoJSON or TOML polygons (`polygon`), with an optional georeference (`georef`),
//! and the morphology the coverage stages apply to noisy masks (`morphology`).

pub mod files;
pub mod georef;
pub mod grid;
pub mod morphology;
mod plausible;
pub mod polygon;
pub mod world;
