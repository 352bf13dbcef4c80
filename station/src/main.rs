//! `agcvg-planner`: plans complete coverage by an energy-limited UAV and a recharging UGV, and
//! runs the ground station. `main` only parses and dispatches; each command is a file of `cli/`.

mod cli;

use clap::Parser;

fn main() {
    let cli = match cli::Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => cli::refuse(e),
    };
    agcvg_agent::cli::init_tracing(cli.command.default_log());
    agcvg_station::mission::allow_outside(cli.allow_outside);
    if let Err(e) = cli.command.run() {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
