//! `serve`: the ground-station planner service.

use super::{runtime, MethodArg};
use agcvg_agent::cli::ctrl_c;
use agcvg_agent::CommonArgs;
use agcvg_planner::PlanOptions;
use agcvg_station::{plan_mission, serve, Mission, ServeConfig};
use anyhow::{bail, Context, Result};
use std::path::PathBuf;

/// Plan a mission and serve it to a fleet over zenoh (the ground-station planner service).
///
/// Stores the mission's segments under agcvg/<fleet>/mission/<mission>/segment/<vehicle>/<seq>,
/// publishes them, answers queries from its store (late or restarted agents fetch their
/// mission and last progress), keeps every vehicle's last state and records the execution.
#[derive(clap::Args)]
pub struct ServeArgs {
    /// The scenario file of a mission (repeatable: one fleet can run several missions, as
    /// long as their vehicle ids differ).
    #[arg(long, required = true)]
    mission: Vec<PathBuf>,
    /// Fleet id.
    #[arg(long)]
    fleet: String,
    /// Planning method.
    #[arg(long, value_enum, default_value = "agcvg")]
    method: MethodArg,
    #[command(flatten)]
    zenoh: CommonArgs,
    /// Write the execution, as it happened, in the plan file format (with several missions:
    /// a directory, one `<mission>.json` each).
    #[arg(long)]
    record: Option<PathBuf>,
    /// Exit 0 once every mission is complete.
    #[arg(long)]
    exit_when_done: bool,
    /// Seconds of battery to keep in reserve (overrides `[uav] reserve`; see `plan`).
    /// With a wall clock a late UGV can only be met with a reserve.
    #[arg(long)]
    reserve: Option<f64>,
}

impl ServeArgs {
    pub fn run(self) -> Result<()> {
        let missions = self.missions()?;
        let zconfig = self
            .zenoh
            .zenoh_config("router")
            .map_err(anyhow::Error::msg)?;
        runtime()?.block_on(async move {
            let session = zenoh::open(zconfig)
                .await
                .map_err(|e| anyhow::anyhow!("cannot open the zenoh session: {e}"))?;
            let locators: Vec<String> = session
                .info()
                .locators()
                .await
                .into_iter()
                .map(|l| l.to_string())
                .collect();
            eprintln!("planner service listening on {}", locators.join(", "));
            let cfg = ServeConfig {
                fleet: self.fleet.clone(),
                exit_when_done: self.exit_when_done,
                progress: None,
            };
            let outcome = serve(&session, &missions, cfg, ctrl_c()).await?;
            let _ = session.close().await;
            for m in &missions {
                if let Some(exec) = outcome.executions.get(&m.id) {
                    eprintln!(
                        "mission {} complete: makespan {:.1} s (planned {:.1} s), {} rendezvous",
                        m.id,
                        exec.metrics.makespan,
                        m.plan.metrics.makespan,
                        exec.rendezvous.len()
                    );
                }
            }
            if self.exit_when_done && outcome.executions.len() < missions.len() {
                bail!(
                    "stopped before every mission completed ({} of {})",
                    outcome.executions.len(),
                    missions.len()
                );
            }
            Ok(())
        })
    }

    /// Every scenario planned and checked, with where its record goes.
    fn missions(&self) -> Result<Vec<Mission>> {
        let mut missions = Vec::new();
        for scenario in &self.mission {
            let (world, plan) = plan_mission(
                scenario,
                self.reserve,
                self.method.into(),
                &PlanOptions::default(),
            )?;
            let id = world.file.name.clone();
            let record = match (&self.record, self.mission.len()) {
                (None, _) => None,
                (Some(p), 1) => Some(p.clone()),
                (Some(dir), _) => {
                    std::fs::create_dir_all(dir)
                        .with_context(|| format!("{}: cannot create", dir.display()))?;
                    Some(dir.join(format!("{id}.json")))
                }
            };
            missions.push(Mission {
                id,
                world,
                plan,
                record,
            });
        }
        Ok(missions)
    }
}
