//! `render`: an existing plan file drawn as SVG.

use super::{read_plan, write_file};
use agcvg_planner::{render_svg, World};
use anyhow::Result;
use std::path::PathBuf;

/// Draw an existing plan file as SVG.
#[derive(clap::Args)]
pub struct RenderArgs {
    /// The scenario file the plan was made for.
    scenario: PathBuf,
    /// The plan file (JSON).
    plan: PathBuf,
    /// Where to write the SVG.
    #[arg(long)]
    svg: PathBuf,
}

impl RenderArgs {
    pub fn run(self) -> Result<()> {
        let world = World::load(&self.scenario)?;
        let plan = read_plan(&self.plan)?;
        write_file(&self.svg, &render_svg(&world, &plan, &world.file.name))
    }
}
