//! `agcvg-planner`: plans complete coverage by an energy-limited UAV and a recharging UGV.

use agcvg_planner::{
    candidates, compare, export, format_table, render_svg, validate, ExportFormat, ExportOptions,
    Method, PlanOptions, Prepared, ValidateOptions, World,
};
use agcvg_shared::{Georef, Plan};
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
        /// Seconds of battery to keep in reserve (overrides `[uav] reserve`): every sortie is
        /// planned to last at most battery - reserve, so the runtime can meet a late UGV.
        #[arg(long)]
        reserve: Option<f64>,
        /// agcvg+ only: stop trying constructions after this many seconds and keep the best
        /// plan found so far (without it every construction is tried and the plan is
        /// deterministic).
        #[arg(long, value_name = "S")]
        time_limit: Option<f64>,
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
    /// Plan a mission and serve it to a fleet over zenoh (the ground-station planner service).
    ///
    /// Stores the mission's segments under agcvg/<fleet>/mission/<mission>/segment/<vehicle>/<seq>,
    /// publishes them, answers queries from its store (late or restarted agents fetch their
    /// mission and last progress), keeps every vehicle's last state and records the execution.
    Serve {
        /// The scenario file of a mission (repeatable: one fleet can run several missions, as
        /// long as their vehicle ids differ).
        #[arg(long, required = true)]
        mission: Vec<PathBuf>,
        /// Fleet id.
        #[arg(long)]
        fleet: String,
        /// Planning method.
        #[arg(long, default_value = "agcvg")]
        method: String,
        /// zenoh endpoints to listen on, e.g. tcp/0.0.0.0:7447 (repeatable).
        #[arg(long)]
        listen: Vec<String>,
        /// zenoh endpoints to connect to (repeatable).
        #[arg(long)]
        connect: Vec<String>,
        /// zenoh mode: router (agents connect as clients) or peer. Default: the configuration
        /// file's mode, or router without one.
        #[arg(long)]
        mode: Option<String>,
        /// A zenoh configuration file (json5); flags given here override it.
        #[arg(long)]
        config: Option<PathBuf>,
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
    },
    /// Simulate whole teams as separate processes: a real deployment in miniature.
    ///
    /// One team (a UAV and its UGV) per scenario file, all in one fleet. This process plans
    /// every mission and runs the planner service (a zenoh router on a free loopback port); each
    /// vehicle is an `agcvg-agent` process connected to it as a client. Vehicle ids are
    /// `<team>-<id>` with the team named after its scenario (`-2`, `-3` for repeats). When every
    /// mission has ended, a report per team compares plan and execution; every execution is
    /// checked by the validator. An agent that dies is reported with its exit status and every
    /// other process is stopped; Ctrl-C stops them all. Exit status 0 only if every mission
    /// completed and validated.
    Sim {
        /// Scenario files, one team each.
        #[arg(required = true)]
        scenarios: Vec<PathBuf>,
        /// The agents' clock: virtual (as fast as possible), scaled:K (wall clock times K) or
        /// real.
        #[arg(long, default_value = "virtual")]
        clock: agcvg_agent::ClockSpec,
        /// Planning method.
        #[arg(long, default_value = "agcvg")]
        method: String,
        /// Fleet id.
        #[arg(long, default_value = "sim")]
        fleet: String,
        /// Write each team's execution (`<team>.json`, plan file format) and a picture of its
        /// planned and executed tracks side by side (`<team>.svg`) here, with `report.json`.
        #[arg(long)]
        record_dir: Option<PathBuf>,
        /// Print the report as JSON on stdout.
        #[arg(long)]
        json: bool,
        /// Progress while it runs (scaled or real clock): auto (bars on a terminal, plain lines
        /// otherwise), plain, or off.
        #[arg(long, default_value = "auto")]
        progress: String,
        /// The agcvg-agent binary (default: next to this one, else on PATH).
        #[arg(long)]
        agent: Option<PathBuf>,
        /// Agents give up after this many seconds (wall clock) without a segment or an answer
        /// from their peer.
        #[arg(long, default_value_t = 120.0)]
        patience: f64,
        /// Log filter for the agents (their last lines are shown when one fails).
        #[arg(long, default_value = "warn")]
        agent_log: String,
        /// Seconds of battery every team keeps in reserve (overrides `[uav] reserve`; see
        /// `plan`). With a scaled or real clock a late UGV can only be met with a reserve.
        #[arg(long)]
        reserve: Option<f64>,
        /// Fault injection: hold vehicle VEHICLE up for SECONDS at mission time T
        /// (`VEHICLE=T:SECONDS`, repeatable; vehicle ids as in the report, e.g.
        /// `field-trial-large-ugv1=200:40`).
        #[arg(long, value_name = "VEHICLE=T:SECONDS")]
        stall: Vec<String>,
    },
    /// Show the state of every vehicle of a running fleet, read from zenoh.
    ///
    /// Connects to a router (the planner service) as a client, asks for every vehicle's last
    /// state and liveliness, and prints one line per vehicle. Works from any machine that
    /// reaches the router.
    Status {
        /// The router's endpoint, e.g. tcp/192.168.1.10:7447 (repeatable).
        #[arg(long)]
        connect: Vec<String>,
        /// Fleet id.
        #[arg(long)]
        fleet: String,
        /// A zenoh configuration file (json5) instead of --connect.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Keep updating (every --interval seconds) until Ctrl-C.
        #[arg(long)]
        watch: bool,
        /// Seconds between updates with --watch.
        #[arg(long, default_value_t = 1.0)]
        interval: f64,
        /// Print JSON instead of a table.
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
    /// Write a plan for a vehicle's own stack or a ground tool.
    ///
    /// Formats: wpl (MAVLink `QGC WPL 110`: home, take-off, waypoints, land or hover-and-hold at
    /// each rendezvous, relative altitude from `[uav] altitude`), qgc-plan (QGroundControl .plan),
    /// goals (the paper's field-stack CSV `id, x, y, type, uav_id` in the vehicle's frame,
    /// relative to launch), geojson (both tracks and the rendezvous, longitude/latitude), csv
    /// (`t,x,y,mode` per track point, map frame). Latitude/longitude come from the scenario's
    /// world file or GeoJSON, or from --origin.
    Export {
        /// The plan file (JSON).
        plan: PathBuf,
        /// Vehicle id (`uav1`, `ugv1`, ...); geojson always writes both.
        #[arg(long)]
        vehicle: Option<String>,
        /// wpl, qgc-plan, goals, geojson or csv.
        #[arg(long)]
        format: String,
        /// Output file; stdout when absent.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Latitude,longitude of the launch point (degrees), for plans without a georeference.
        #[arg(long, value_name = "LAT,LON")]
        origin: Option<String>,
        /// Launch heading: where the vehicles' fronts point, degrees clockwise from north.
        #[arg(long, default_value_t = 0.0)]
        heading: f64,
        /// Axes of the UGV frame, X,Y (forward, back, left, right, east, west, north, south).
        #[arg(long, default_value = "left,forward")]
        ugv_axes: String,
        /// Axes of the UAV frame, X,Y.
        #[arg(long, default_value = "forward,right")]
        uav_axes: String,
        /// Origin of the UAV frame in the UGV frame, X,Y metres (the paper: 0,1).
        #[arg(long, default_value = "0,1", allow_hyphen_values = true)]
        uav_origin: String,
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
    let cli = Cli::parse();
    // The service is long-running: say what happens by default; batch commands stay quiet.
    let default = match cli.command {
        Command::Serve { .. } => "info,zenoh=warn",
        Command::Sim { .. } => "warn,agcvg_planner::sim=info",
        _ => "warn",
    };
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default)),
        )
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
    let result = match cli.command {
        Command::Plan {
            scenario,
            method,
            out,
            svg,
            reserve,
            time_limit,
        } => cmd_plan(
            &scenario,
            &method,
            out.as_deref(),
            svg.as_deref(),
            reserve,
            time_limit,
        ),
        Command::Compare { scenarios, json } => cmd_compare(&scenarios, json),
        Command::Ablation { scenarios } => cmd_ablation(&scenarios),
        Command::Serve {
            mission,
            fleet,
            method,
            listen,
            connect,
            mode,
            config,
            record,
            exit_when_done,
            reserve,
        } => cmd_serve(
            &mission,
            &fleet,
            &method,
            agcvg_agent::Endpoints {
                mode: match (mode, &config) {
                    (Some(m), _) => m,
                    (None, Some(_)) => String::new(),
                    (None, None) => "router".into(),
                },
                connect,
                listen,
            },
            config.as_deref(),
            record,
            exit_when_done,
            reserve,
        ),
        Command::Sim {
            scenarios,
            clock,
            method,
            fleet,
            record_dir,
            json,
            progress,
            agent,
            patience,
            agent_log,
            reserve,
            stall,
        } => (|| {
            let progress = match progress.as_str() {
                "auto" => agcvg_planner::sim::ProgressStyle::Auto,
                "plain" => agcvg_planner::sim::ProgressStyle::Plain,
                "off" => agcvg_planner::sim::ProgressStyle::Off,
                other => bail!("--progress must be auto, plain or off, got `{other}`"),
            };
            if !(patience.is_finite() && patience > 0.0) {
                bail!("--patience must be a positive number of seconds, got {patience}");
            }
            let opts = agcvg_planner::sim::SimOptions {
                scenarios,
                method: method.parse()?,
                clock,
                fleet,
                record_dir,
                agent: agent.unwrap_or_else(agcvg_planner::sim::default_agent),
                progress,
                patience: std::time::Duration::from_secs_f64(patience),
                agent_log,
                stalls: stall
                    .iter()
                    .map(|s| parse_stall(s))
                    .collect::<Result<_>>()?,
            };
            cmd_sim(&opts, json, reserve)
        })(),
        Command::Status {
            connect,
            fleet,
            config,
            watch,
            interval,
            json,
        } => cmd_status(&connect, &fleet, config.as_deref(), watch, interval, json),
        Command::Export {
            plan,
            vehicle,
            format,
            out,
            origin,
            heading,
            ugv_axes,
            uav_axes,
            uav_origin,
        } => (|| {
            let opts = ExportOptions {
                heading_deg: heading,
                ugv_axes: ugv_axes
                    .parse()
                    .map_err(|e| anyhow::anyhow!("--ugv-axes: {e}"))?,
                uav_axes: uav_axes
                    .parse()
                    .map_err(|e| anyhow::anyhow!("--uav-axes: {e}"))?,
                uav_origin: pair(&uav_origin).context("--uav-origin")?,
                origin: origin
                    .as_deref()
                    .map(pair)
                    .transpose()
                    .context("--origin")?,
            };
            cmd_export(&plan, vehicle.as_deref(), &format, out.as_deref(), &opts)
        })(),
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

/// Loads a scenario and applies `--reserve`.
fn load_world(scenario: &Path, reserve: Option<f64>) -> Result<World> {
    let mut world = World::load(scenario)?;
    if let Some(r) = reserve {
        world
            .set_reserve(r)
            .map_err(|e| anyhow::anyhow!("--reserve: {e}"))?;
    }
    Ok(world)
}

fn cmd_plan(
    scenario: &Path,
    method: &str,
    out: Option<&Path>,
    svg: Option<&Path>,
    reserve: Option<f64>,
    time_limit: Option<f64>,
) -> Result<()> {
    let method: Method = method.parse()?;
    let world = load_world(scenario, reserve)?;
    let started = Instant::now();
    let mut options = PlanOptions::default();
    if let Some(t) = time_limit {
        if !(t.is_finite() && t > 0.0) {
            bail!("--time-limit must be a positive number of seconds, got {t}");
        }
        options.time_limit = Some(std::time::Duration::from_secs_f64(t));
    }
    options.progress = Some(std::sync::Arc::new(|line: &str| eprintln!("{line}")));
    let prep = Prepared::new(&world, &options)?;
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
        None => emit(&(json + "\n"))?,
    }
    let m = &plan.metrics;
    eprintln!(
        "{} / {}: {} rendezvous, {} sorties (largest {:.1} s of {:.0} s), overhead {:.2}% (lower bound {:.2}%), makespan {:.1} s (lower bound {:.1} s), UAV hover {:.1} s, UGV wait {:.1} s, coverage UAV {:.2}% UGV {:.2}%, t_max {:.1} s, {} repairs, planned in {:.0} ms",
        plan.scenario,
        plan.method,
        m.rendezvous,
        m.sorties,
        m.max_airborne,
        plan.params.uav.battery,
        m.overhead * 100.0,
        m.overhead_lower_bound.unwrap_or(0.0) * 100.0,
        m.makespan,
        m.makespan_lower_bound.unwrap_or(0.0),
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
        emit(&(serde_json::to_string_pretty(&rows)? + "\n"))
    } else {
        emit(&format_table(&rows))
    }
}

fn cmd_ablation(scenarios: &[PathBuf]) -> Result<()> {
    // construction -> (overheads, makespans relative to agcvg's)
    use std::fmt::Write;
    let mut out = String::new();
    let mut table: Vec<(String, Vec<f64>, Vec<f64>)> = Vec::new();
    let _ = writeln!(
        out,
        "{:<20} {:<18} {:>9} {:>11} {:>8}",
        "scenario", "construction", "overhead", "makespan s", "sorties"
    );
    for path in scenarios {
        let world = World::load(path)?;
        let prep = Prepared::new(&world, &PlanOptions::default())?;
        let cands = candidates(&prep);
        let Some(base) = cands
            .iter()
            .find(|c| c.name == "agcvg")
            .or(cands.first())
            .map(|c| c.makespan)
        else {
            anyhow::bail!("{}: no construction plans this scenario", path.display());
        };
        for c in &cands {
            let _ = writeln!(
                out,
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
    let _ = writeln!(out, "\nmean over {} scenarios:", scenarios.len());
    let _ = writeln!(
        out,
        "{:<18} {:>9} {:>22} {:>10}",
        "construction", "overhead", "makespan / agcvg's", "scenarios"
    );
    for (name, o, mk) in &table {
        let _ = writeln!(
            out,
            "{:<18} {:>8.2}% {:>22.4} {:>10}",
            name,
            o.iter().sum::<f64>() / o.len() as f64 * 100.0,
            mk.iter().sum::<f64>() / mk.len() as f64,
            o.len()
        );
    }
    emit(&out)
}

#[allow(clippy::too_many_arguments)]
fn cmd_serve(
    scenarios: &[PathBuf],
    fleet: &str,
    method: &str,
    endpoints: agcvg_agent::Endpoints,
    config: Option<&Path>,
    record: Option<PathBuf>,
    exit_when_done: bool,
    reserve: Option<f64>,
) -> Result<()> {
    let method: Method = method.parse()?;
    let mut missions = Vec::new();
    for scenario in scenarios {
        let world = load_world(scenario, reserve)?;
        let plan = Prepared::new(&world, &PlanOptions::default())?
            .plan(method)
            .with_context(|| format!("{}: cannot plan", scenario.display()))?;
        let id = world.file.name.clone();
        let record = match (&record, scenarios.len()) {
            (None, _) => None,
            (Some(p), 1) => Some(p.clone()),
            (Some(dir), _) => {
                std::fs::create_dir_all(dir)
                    .with_context(|| format!("{}: cannot create", dir.display()))?;
                Some(dir.join(format!("{id}.json")))
            }
        };
        missions.push(agcvg_planner::Mission {
            id,
            world,
            plan,
            record,
        });
    }
    let zconfig = agcvg_agent::zenoh_config(&endpoints, config).map_err(anyhow::Error::msg)?;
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
        let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
        tokio::spawn(async move {
            let _ = tokio::signal::ctrl_c().await;
            let _ = stop_tx.send(true);
        });
        let cfg = agcvg_planner::ServeConfig {
            fleet: fleet.to_string(),
            exit_when_done,
            progress: None,
        };
        let outcome = agcvg_planner::serve(&session, &missions, cfg, stop_rx).await?;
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
        if exit_when_done && outcome.executions.len() < missions.len() {
            bail!(
                "stopped before every mission completed ({} of {})",
                outcome.executions.len(),
                missions.len()
            );
        }
        Ok(())
    })
}

fn runtime() -> Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .context("cannot start the async runtime")
}

fn cmd_sim(opts: &agcvg_planner::sim::SimOptions, json: bool, reserve: Option<f64>) -> Result<()> {
    use agcvg_planner::sim;
    agcvg_shared::keys::check_id(&opts.fleet).context("--fleet")?;
    let started = Instant::now();
    let teams = sim::plan_teams(&opts.scenarios, opts.method, reserve)?;
    let ids: Vec<&str> = teams
        .iter()
        .flat_map(|t| t.plan.vehicles.iter().map(|v| v.id.as_str()))
        .collect();
    for (v, _, _) in &opts.stalls {
        if !ids.contains(&v.as_str()) {
            bail!(
                "--stall: no vehicle `{v}` in this simulation (vehicles: {})",
                ids.join(", ")
            );
        }
    }
    if opts.clock != agcvg_agent::ClockSpec::Virtual {
        for t in teams.iter().filter(|t| t.world.file.uav.reserve.is_none()) {
            eprintln!(
                "warning: team {} plans without a battery reserve: a UGV late by even a moment would leave its UAV no battery to reach it (give --reserve SECONDS)",
                t.name
            );
        }
    }
    let planning_s = started.elapsed().as_secs_f64();
    eprintln!(
        "planned {} teams in {:.2} s; starting the planner service and {} agents ({} clock)",
        teams.len(),
        planning_s,
        teams.iter().map(|t| t.plan.vehicles.len()).sum::<usize>(),
        opts.clock
    );
    let report = runtime()?.block_on(async {
        let (tx, rx) = tokio::sync::watch::channel(false);
        tokio::spawn(async move {
            if tokio::signal::ctrl_c().await.is_ok() {
                let _ = tx.send(true);
            }
        });
        sim::run_sim(opts, teams, planning_s, rx).await
    })?;
    if let Some(dir) = &opts.record_dir {
        let path = dir.join("report.json");
        write_file(&path, &serde_json::to_string_pretty(&report)?)?;
    }
    if json {
        emit(&(serde_json::to_string_pretty(&report)? + "\n"))?;
    } else {
        emit(&sim::format_report(&report))?;
    }
    if !report.ok {
        bail!(
            "the simulation did not succeed{}",
            report
                .stopped
                .as_deref()
                .map(|s| format!(": {s}"))
                .unwrap_or_default()
        );
    }
    Ok(())
}

fn cmd_status(
    connect: &[String],
    fleet: &str,
    config: Option<&Path>,
    watch: bool,
    interval: f64,
    json: bool,
) -> Result<()> {
    use agcvg_planner::status::{fleet_status, format_status};
    use std::io::IsTerminal;
    if connect.is_empty() && config.is_none() {
        bail!("give the router's endpoint with --connect (e.g. tcp/192.168.1.10:7447) or a --config file");
    }
    if !(interval.is_finite() && interval > 0.0) {
        bail!("--interval must be a positive number of seconds, got {interval}");
    }
    let endpoints = agcvg_agent::Endpoints {
        mode: if config.is_some() {
            String::new()
        } else {
            "client".into()
        },
        connect: connect.to_vec(),
        listen: vec![],
    };
    let zconfig = agcvg_agent::zenoh_config(&endpoints, config).map_err(anyhow::Error::msg)?;
    runtime()?.block_on(async move {
        let session = tokio::time::timeout(std::time::Duration::from_secs(10), async {
            zenoh::open(zconfig).await
        })
        .await
        .map_err(|_| anyhow::anyhow!("no router answered at {} within 10 s", connect.join(", ")))?
        .map_err(|e| anyhow::anyhow!("cannot connect to {}: {e}", connect.join(", ")))?;
        let tty = std::io::stdout().is_terminal();
        loop {
            let st = fleet_status(&session, fleet, std::time::Duration::from_secs(2)).await?;
            let text = if json {
                serde_json::to_string(&st)? + "\n"
            } else {
                format_status(&st)
            };
            if watch && tty && !json {
                // Redraw in place: clear the screen, cursor home.
                emit(&format!("\x1b[2J\x1b[H{text}"))?;
            } else {
                emit(&text)?;
                if watch && !json {
                    emit("\n")?;
                }
            }
            if !watch {
                break;
            }
            tokio::select! {
                _ = tokio::time::sleep(std::time::Duration::from_secs_f64(interval)) => {}
                _ = tokio::signal::ctrl_c() => break,
            }
        }
        let _ = session.close().await;
        Ok(())
    })
}

/// `VEHICLE=T:SECONDS`.
fn parse_stall(s: &str) -> Result<(String, f64, f64)> {
    let bad = || anyhow::anyhow!("--stall: expected VEHICLE=T:SECONDS, got `{s}`");
    let (v, rest) = s.split_once('=').ok_or_else(bad)?;
    let (t, d) = rest.split_once(':').ok_or_else(bad)?;
    let (t, d): (f64, f64) = (
        t.trim().parse().map_err(|_| bad())?,
        d.trim().parse().map_err(|_| bad())?,
    );
    if v.is_empty() || !(t.is_finite() && d.is_finite() && t >= 0.0 && d >= 0.0) {
        return Err(bad());
    }
    Ok((v.to_string(), t, d))
}

/// Two comma-separated numbers.
fn pair(s: &str) -> Result<(f64, f64)> {
    let (a, b) = s
        .split_once(',')
        .with_context(|| format!("expected two numbers A,B, got `{s}`"))?;
    let a: f64 = a
        .trim()
        .parse()
        .with_context(|| format!("`{a}` is not a number"))?;
    let b: f64 = b
        .trim()
        .parse()
        .with_context(|| format!("`{b}` is not a number"))?;
    Ok((a, b))
}

fn cmd_export(
    plan: &Path,
    vehicle: Option<&str>,
    format: &str,
    out: Option<&Path>,
    opts: &ExportOptions,
) -> Result<()> {
    let format: ExportFormat = format.parse()?;
    let text = std::fs::read_to_string(plan)
        .with_context(|| format!("{}: cannot read", plan.display()))?;
    let plan: Plan = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a plan file", plan.display()))?;
    if let (None, Some(Georef::Affine { residual_m, .. })) = (opts.origin, &plan.georef) {
        eprintln!("georeference: affine fit of the world file's control points, largest residual {residual_m:.2} m");
    }
    let body = export(&plan, vehicle, format, opts)?;
    match out {
        Some(p) => write_file(p, &body),
        None => emit(&body),
    }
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
        emit(&format!(
            "{}\n",
            format_args!(
                "valid: {} sorties, makespan {:.1} s, coverage UAV {:.2}% UGV {:.2}%",
                report.metrics.sorties,
                report.metrics.makespan,
                report.metrics.uav_coverage * 100.0,
                report.metrics.ugv_coverage * 100.0
            )
        ))
    } else {
        let list: String = report
            .violations
            .iter()
            .map(|v| format!("violation: {v}\n"))
            .collect();
        emit(&list)?;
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

/// Writes to stdout; a reader that went away (`| head`) is not an error.
fn emit(text: &str) -> Result<()> {
    use std::io::Write;
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => other.context("cannot write to stdout"),
    }
}

fn write_file(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).with_context(|| format!("{}: cannot write", path.display()))
}
