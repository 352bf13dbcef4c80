//! `agcvg-planner`: plans complete coverage by an energy-limited UAV and a recharging UGV.

use agcvg_planner::{
    candidates, compare, format_table, render_svg, validate, Method, PlanOptions, Prepared,
    ValidateOptions, World,
};
use agcvg_shared::Plan;
use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Coverage planning for an energy-limited UAV and a UGV that carries its charging pad
/// (AG-Cvg, Karapetyan et al., ICRA 2024).
///
/// A scenario file (TOML) names the two regions, the vehicles and the battery; `plan` turns it
/// into a plan file whose tracks obey the time and energy model, `compare` reproduces the paper's
/// comparison of AG-Cvg against the greedy baseline, `validate` checks any plan file.
/// Set RUST_LOG=debug for the planner's reasoning.
#[derive(Parser)]
#[command(name = "agcvg-planner", version)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Plan one scenario and write the plan file (stdout without --out).
    Plan {
        /// The scenario file (TOML).
        scenario: PathBuf,
        /// Planning method: agcvg (the paper's), greedy (its baseline) or agcvg+ (beyond the
        /// paper: never worse than agcvg in overhead or makespan).
        #[arg(long, default_value = "agcvg")]
        method: String,
        /// Where to write the plan (JSON); stdout when absent.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Also draw the plan as an SVG picture here.
        #[arg(long)]
        svg: Option<PathBuf>,
    },
    /// Run every method on each scenario and print the paper's comparison table.
    Compare {
        /// Scenario files.
        #[arg(required = true)]
        scenarios: Vec<PathBuf>,
        /// Print the comparison as JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Measure what each idea of agcvg+ contributes: every construction it considers, on each
    /// scenario, with the mean over all of them.
    Ablation {
        /// Scenario files.
        #[arg(required = true)]
        scenarios: Vec<PathBuf>,
    },
    /// Check a plan file against its scenario and the time and energy model.
    Validate {
        /// The scenario file the plan was made for.
        scenario: PathBuf,
        /// The plan file (JSON).
        plan: PathBuf,
        /// Smallest accepted coverage of each region, as a fraction.
        #[arg(long, default_value_t = 0.99)]
        min_coverage: f64,
    },
    /// Draw an existing plan file as SVG.
    Render {
        /// The scenario file the plan was made for.
        scenario: PathBuf,
        /// The plan file (JSON).
        plan: PathBuf,
        /// Where to write the SVG.
        #[arg(long)]
        svg: PathBuf,
    },
}

fn main() {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Plan {
            scenario,
            method,
            out,
            svg,
        } => cmd_plan(&scenario, &method, out.as_deref(), svg.as_deref()),
        Command::Compare { scenarios, json } => cmd_compare(&scenarios, json),
        Command::Ablation { scenarios } => cmd_ablation(&scenarios),
        Command::Validate {
            scenario,
            plan,
            min_coverage,
        } => cmd_validate(&scenario, &plan, min_coverage),
        Command::Render {
            scenario,
            plan,
            svg,
        } => load_world_and_plan(&scenario, &plan).and_then(|(world, plan)| {
            write_file(&svg, &render_svg(&world, &plan, &world.file.name))
        }),
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn cmd_plan(scenario: &Path, method: &str, out: Option<&Path>, svg: Option<&Path>) -> Result<()> {
    let method: Method = method.parse()?;
    let world = World::load(scenario)?;
    let started = Instant::now();
    let prep = Prepared::new(&world, &PlanOptions::default())?;
    let mut plan = prep.plan(method)?;
    plan.metrics.planning_ms = started.elapsed().as_secs_f64() * 1e3;
    let report = validate(&plan, &world, ValidateOptions::default());
    if let Some(p) = svg {
        let title = format!("{} ({})", world.file.name, method.name());
        write_file(p, &render_svg(&world, &plan, &title))?;
    }
    if !report.is_valid() {
        bail!(
            "internal error: the plan fails validation (not written): {}",
            report.violations.join("; ")
        );
    }
    let json = serde_json::to_string_pretty(&plan)?;
    match out {
        Some(p) => write_file(p, &json)?,
        None => println!("{json}"),
    }
    let m = &plan.metrics;
    eprintln!(
        "{} / {}: {} rendezvous, {} sorties (largest {:.1} s of {:.0} s), overhead {:.2}%, makespan {:.1} s, UAV hover {:.1} s, UGV wait {:.1} s, coverage UAV {:.2}% UGV {:.2}%, t_max {:.1} s, {} repairs, planned in {:.0} ms",
        plan.scenario,
        plan.method,
        m.rendezvous,
        m.sorties,
        m.max_airborne,
        plan.params.uav.battery,
        m.overhead * 100.0,
        m.makespan,
        m.uav_hover,
        m.ugv_wait,
        m.uav_coverage * 100.0,
        m.ugv_coverage * 100.0,
        m.t_max.unwrap_or(0.0),
        m.repairs.unwrap_or(0),
        m.planning_ms
    );
    Ok(())
}

fn cmd_compare(scenarios: &[PathBuf], json: bool) -> Result<()> {
    let rows = compare(scenarios);
    if json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
    } else {
        print!("{}", format_table(&rows));
    }
    Ok(())
}

fn cmd_ablation(scenarios: &[PathBuf]) -> Result<()> {
    // construction -> (overheads, makespans relative to agcvg's)
    let mut table: Vec<(String, Vec<f64>, Vec<f64>)> = Vec::new();
    println!(
        "{:<20} {:<18} {:>9} {:>11} {:>8}",
        "scenario", "construction", "overhead", "makespan s", "sorties"
    );
    for path in scenarios {
        let world = World::load(path)?;
        let prep = Prepared::new(&world, &PlanOptions::default())?;
        let cands = candidates(&prep)?;
        let base = cands[0].makespan;
        for c in &cands {
            println!(
                "{:<20} {:<18} {:>8.2}% {:>11.0} {:>8}",
                world.file.name,
                c.name,
                c.overhead * 100.0,
                c.makespan,
                c.outcome.timeline.sorties.len()
            );
            match table.iter_mut().find(|t| t.0 == c.name) {
                Some(t) => {
                    t.1.push(c.overhead);
                    t.2.push(c.makespan / base);
                }
                None => table.push((c.name.clone(), vec![c.overhead], vec![c.makespan / base])),
            }
        }
    }
    println!("\nmean over {} scenarios:", scenarios.len());
    println!(
        "{:<18} {:>9} {:>22} {:>10}",
        "construction", "overhead", "makespan / agcvg's", "scenarios"
    );
    for (name, o, mk) in &table {
        println!(
            "{:<18} {:>8.2}% {:>22.4} {:>10}",
            name,
            o.iter().sum::<f64>() / o.len() as f64 * 100.0,
            mk.iter().sum::<f64>() / mk.len() as f64,
            o.len()
        );
    }
    Ok(())
}

fn cmd_validate(scenario: &Path, plan: &Path, min_coverage: f64) -> Result<()> {
    let (world, plan) = load_world_and_plan(scenario, plan)?;
    let report = validate(
        &plan,
        &world,
        ValidateOptions {
            min_coverage,
            check_metrics: true,
        },
    );
    if report.is_valid() {
        println!(
            "valid: {} sorties, makespan {:.1} s, coverage UAV {:.2}% UGV {:.2}%",
            report.metrics.sorties,
            report.metrics.makespan,
            report.metrics.uav_coverage * 100.0,
            report.metrics.ugv_coverage * 100.0
        );
        Ok(())
    } else {
        for v in &report.violations {
            println!("violation: {v}");
        }
        bail!("{} violations", report.violations.len())
    }
}

fn load_world_and_plan(scenario: &Path, plan: &Path) -> Result<(World, Plan)> {
    let world = World::load(scenario)?;
    let text = std::fs::read_to_string(plan)
        .with_context(|| format!("{}: cannot read", plan.display()))?;
    let plan: Plan = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a plan file", plan.display()))?;
    Ok((world, plan))
}

fn write_file(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).with_context(|| format!("{}: cannot write", path.display()))
}
