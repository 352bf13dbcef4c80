//! `render`: an existing plan file drawn as SVG.

use super::{check_outputs, one_stdio, read_plan, write_file};
use agcvg_planner::render_svg;
use agcvg_station::load_world;
use anyhow::Result;
use std::path::PathBuf;

/// Draw an existing plan file as SVG.
#[derive(clap::Args)]
pub struct RenderArgs {
    /// The scenario file the plan was made for; `-` for stdin.
    scenario: PathBuf,
    /// The plan file (JSON); `-` for stdin.
    plan: PathBuf,
    /// Where to write the SVG; `-` for stdout.
    #[arg(long)]
    svg: PathBuf,
}

impl RenderArgs {
    pub fn run(self) -> Result<()> {
        one_stdio(&[
            ("the scenario", Some(self.scenario.as_path())),
            ("the plan", Some(self.plan.as_path())),
        ])?;
        check_outputs(&[("--svg", Some(self.svg.as_path()))])?;
        let world = load_world(&self.scenario, None)?;
        let plan = read_plan(&self.plan)?;
        write_file(&self.svg, &render_svg(&world, &plan, &world.file.name))
    }
}
