//! The command line: one file per command, each an `Args` struct with a `run`. Typed flags:
//! methods, formats and progress styles are value enums; stalls, axes and coordinate pairs parse
//! with `FromStr`; the zenoh flags are the agents' [`CommonArgs`](agcvg_agent::CommonArgs).

mod ablation;
mod chaos;
mod command;
mod compare;
mod export;
mod fleet;
mod journal;
mod plan;
mod render;
mod serve;
mod sim;
mod status;
mod validate;
mod vehicles;

use agcvg_station::is_stdio;
use anyhow::{Context, Result};
use clap::{Parser, Subcommand, ValueEnum};
use std::path::Path;

/// Coverage planning for an energy-limited UAV and a UGV that carries its charging pad
/// (AG-Cvg, Karapetyan et al., ICRA 2024).
///
/// A scenario file (TOML) names the two regions, the vehicles and the battery; `plan` turns it
/// into a plan file whose tracks obey the time and energy model, `compare` reproduces the paper's
/// comparison of AG-Cvg against the greedy baseline, `validate` checks any plan file.
/// Set RUST_LOG=debug for the planner's reasoning.
#[derive(Parser)]
#[command(name = "agcvg-planner", version)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
    /// Let scenarios name files outside their own folder (absolute paths, `..`, links out of
    /// it). Off by default: a scenario from elsewhere reads only its own files.
    #[arg(long, global = true)]
    pub allow_outside: bool,
}

#[derive(Subcommand)]
pub enum Command {
    Plan(plan::PlanArgs),
    Compare(compare::CompareArgs),
    Serve(serve::ServeArgs),
    Sim(sim::SimArgs),
    Status(status::StatusArgs),
    Ablation(ablation::AblationArgs),
    Export(export::ExportArgs),
    Validate(validate::ValidateArgs),
    Render(render::RenderArgs),
    Fleet(fleet::FleetArgs),
    Chaos(chaos::ChaosArgs),
    Journal(journal::JournalArgs),
    Command(command::CommandArgs),
}

impl Command {
    /// The log filter without `RUST_LOG`: the service is long-running and says what happens;
    /// batch commands stay quiet.
    pub fn default_log(&self) -> &'static str {
        match self {
            Command::Serve(_) => "info,zenoh=warn",
            Command::Sim(_) => "warn,agcvg_station::sim=info",
            Command::Chaos(_) => "warn",
            _ => "warn",
        }
    }

    pub fn run(self) -> Result<()> {
        match self {
            Command::Plan(a) => a.run(),
            Command::Compare(a) => a.run(),
            Command::Serve(a) => a.run(),
            Command::Sim(a) => a.run(),
            Command::Status(a) => a.run(),
            Command::Ablation(a) => a.run(),
            Command::Export(a) => a.run(),
            Command::Validate(a) => a.run(),
            Command::Render(a) => a.run(),
            Command::Fleet(a) => a.run(),
            Command::Chaos(a) => a.run(),
            Command::Journal(a) => a.run(),
            Command::Command(a) => a.run(),
        }
    }
}

/// A planning method on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum MethodArg {
    /// AG-Cvg as in the paper.
    Agcvg,
    /// The paper's greedy baseline.
    Greedy,
    /// Beyond the paper: never worse than agcvg or greedy in overhead or makespan.
    #[value(name = "agcvg+")]
    AgcvgPlus,
}

impl From<MethodArg> for agcvg_planner::Method {
    fn from(m: MethodArg) -> Self {
        match m {
            MethodArg::Agcvg => agcvg_planner::Method::Agcvg,
            MethodArg::Greedy => agcvg_planner::Method::Greedy,
            MethodArg::AgcvgPlus => agcvg_planner::Method::AgcvgPlus,
        }
    }
}

/// Ends the process for a command line clap refused: exit status 2 (usage, as docs/runtime.md
/// lists it) for anything that does not parse or whose value is out of range (an unknown method,
/// a clock that does not parse, a heading of 400), with `unknown <what>` or the parser's reason;
/// help and version are 0. A negative number read as an option (`--wind -3`) gets the form that
/// passes it (`--wind=-3`).
pub fn refuse(e: clap::Error) -> ! {
    use clap::error::{ContextKind, ContextValue, ErrorKind};
    let text = |k| match e.get(k) {
        Some(ContextValue::String(s)) => s.clone(),
        _ => String::new(),
    };
    match e.kind() {
        ErrorKind::InvalidValue => {
            let arg = text(ContextKind::InvalidArg);
            let value = text(ContextKind::InvalidValue);
            let known = match e.get(ContextKind::ValidValue) {
                Some(ContextValue::Strings(v)) => v.join(", "),
                _ => String::new(),
            };
            let what = arg
                .trim_start_matches('-')
                .split([' ', '=', '<'])
                .next()
                .unwrap_or("")
                .replace('-', " ");
            eprintln!("error: {arg}: unknown {what} `{value}` (known: {known})");
            std::process::exit(USAGE);
        }
        ErrorKind::ValueValidation => {
            let _ = e.print();
            std::process::exit(USAGE);
        }
        ErrorKind::UnknownArgument => {
            let arg = text(ContextKind::InvalidArg);
            let args: Vec<String> = std::env::args().collect();
            let option = args
                .iter()
                .position(|a| *a == arg)
                .and_then(|k| k.checked_sub(1))
                .map(|k| args[k].as_str())
                .filter(|o| o.starts_with("--") && !o.contains('='));
            match (arg.parse::<f64>().is_ok(), option) {
                (true, Some(option)) => {
                    eprintln!(
                        "error: `{arg}` after {option} reads as an option; a negative value is written {option}={arg}"
                    );
                    std::process::exit(USAGE);
                }
                _ => e.exit(),
            }
        }
        _ => e.exit(),
    }
}

/// The exit status of a command line that does not parse (docs/runtime.md).
pub const USAGE: i32 = 2;

/// A reserve of battery (`--reserve SECONDS`): a finite number, 0 or more. A negative one is
/// refused with what a reserve is (not with clap's `-- -5`, which cannot work for a value).
pub fn parse_reserve(s: &str) -> Result<f64, String> {
    let r: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a number of seconds"))?;
    if !r.is_finite() || r < 0.0 {
        return Err(format!(
            "a reserve of {s} s: the reserve is the seconds of battery every sortie keeps back, 0 or more"
        ));
    }
    Ok(r)
}

/// A tokio runtime for the commands that talk zenoh (which needs a multi-thread runtime).
pub fn runtime() -> Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .context("cannot start the async runtime")
}

/// Writes to stdout; a reader that went away (`| head`) is not an error.
pub fn emit(text: &str) -> Result<()> {
    use std::io::Write;
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => other.context("cannot write to stdout"),
    }
}

/// Writes a whole file (stdout for `-`), naming it on failure: whole or not at all, never
/// through a symbolic link (`agcvg_station::files`).
pub fn write_file(path: &Path, text: &str) -> Result<()> {
    if is_stdio(path) {
        return emit(text);
    }
    agcvg_station::files::write_atomic(path, text.as_bytes())
        .with_context(|| format!("{}: cannot write", path.display()))
}

/// Refuses, before any work, an output that [`write_file`] would refuse (a symbolic link, a
/// folder, a missing folder); `None` and `-` pass.
pub fn check_outputs(paths: &[(&str, Option<&Path>)]) -> Result<()> {
    for (flag, path) in paths {
        if let Some(p) = path {
            agcvg_station::files::check_output(p)
                .with_context(|| format!("{flag} {}", p.display()))?;
        }
    }
    Ok(())
}

/// Reads a whole file (stdin for `-`) of at most `limit` bytes, naming it on failure: only a
/// regular file (a FIFO would hang the command).
pub fn read_text(path: &Path, limit: u64) -> Result<String> {
    if is_stdio(path) {
        let mut text = String::new();
        std::io::Read::read_to_string(
            &mut std::io::Read::take(std::io::stdin(), limit + 1),
            &mut text,
        )
        .context("<stdin>: cannot read")?;
        if text.len() as u64 > limit {
            anyhow::bail!(
                "<stdin>: more than {} MiB, the most it may hold",
                limit >> 20
            );
        }
        return Ok(text);
    }
    agcvg_planner::read_text_limited(path, limit)
        .with_context(|| format!("{}: cannot read", path.display()))
}

/// Reads a plan file (stdin for `-`), naming it on failure.
pub fn read_plan(path: &Path) -> Result<agcvg_shared::Plan> {
    let text = read_text(path, agcvg_planner::MAX_PLAN)?;
    let name = if is_stdio(path) {
        "<stdin>".into()
    } else {
        path.display().to_string()
    };
    let plan: agcvg_shared::Plan =
        serde_json::from_str(&text).with_context(|| format!("{name}: not a plan file"))?;
    plan.plausible()
        .map_err(|why| anyhow::anyhow!("{name}: not a plausible plan: {why}"))?;
    Ok(plan)
}

/// Refuses a list of files (scenarios) that names `-` (stdin) more than once.
pub fn one_stdin(paths: &[std::path::PathBuf]) -> Result<()> {
    if paths.iter().filter(|p| is_stdio(p)).count() > 1 {
        anyhow::bail!("`-` (stdin) can be only one of the scenarios");
    }
    Ok(())
}

/// Refuses two of `paths` that are both `-` (stdin or stdout can serve one of them only).
pub fn one_stdio(paths: &[(&str, Option<&Path>)]) -> Result<()> {
    let dashes: Vec<&str> = paths
        .iter()
        .filter(|(_, p)| p.is_some_and(is_stdio))
        .map(|(name, _)| *name)
        .collect();
    if dashes.len() > 1 {
        anyhow::bail!(
            "{} would share stdin or stdout (`-`): give a file for all but one",
            dashes.join(" and ")
        );
    }
    Ok(())
}

/// A `--lease` in seconds, from 0.5 (keep-alives at 125 ms) to `max`.
pub fn lease_seconds(s: &str, max: f64) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|e| format!("`{s}`: {e}"))?;
    if (0.5..=max).contains(&v) {
        Ok(v)
    } else {
        Err(format!("`{s}`: a lease is from 0.5 to {max} seconds"))
    }
}
