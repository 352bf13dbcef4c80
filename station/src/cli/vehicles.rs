//! `--vehicles`: what the agents of `sim` and `chaos` drive, their built-in vehicle or
//! simulated MAVLink autopilots, and the flags of the latter.

use agcvg_agent::{ClockSpec, VehicleStall};
use agcvg_station::sim;
use anyhow::{bail, Result};
use clap::ValueEnum;
use std::path::{Path, PathBuf};

/// What the agents drive (`--vehicles`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Vehicles {
    /// The agents' built-in vehicle: wherever the plan says, when it says.
    Simulated,
    /// Each team on two simulated MAVLink autopilots (`agcvg-vehicle-sim` processes, UDP on
    /// loopback): the agents follow what the vehicles report.
    Mavlink,
}

/// The flags of `--vehicles mavlink`.
#[derive(clap::Args)]
pub struct VehicleArgs {
    /// What the agents drive: `simulated` (their built-in vehicle, wherever the plan says) or
    /// `mavlink` (each team on two simulated autopilots, a copter that rides on the rover's pad
    /// between sorties and the rover, `agcvg-vehicle-sim` processes on UDP loopback; the
    /// agents run `--autopilot` on them and follow what they report; a scaled or real clock;
    /// docs/vehicles.md).
    #[arg(long, value_enum, default_value = "simulated")]
    vehicles: Vehicles,
    /// With --vehicles mavlink: the firmware both simulators play and the agents speak to.
    #[arg(long, default_value = "px4", value_parser = ["px4", "ardupilot"])]
    firmware: String,
    /// With --vehicles mavlink: the agcvg-vehicle-sim binary (default: next to the agent, else
    /// on PATH).
    #[arg(long, value_name = "PATH")]
    vehicle_sim: Option<PathBuf>,
    /// With --vehicles mavlink: the agents' acceptance radius, m (a point is reached when the
    /// vehicle reports itself within it), and the record's position tolerance.
    #[arg(long, value_name = "M", default_value_t = 1.0)]
    acceptance_radius: f64,
    /// With --vehicles mavlink: the UAV's flight altitude, m above its take-off point
    /// (default: each scenario's `[uav] altitude`, 3 m without one: the height its take-off and
    /// landing times are for).
    #[arg(long, value_name = "M")]
    altitude: Option<f64>,
    /// With --vehicles mavlink: mean wind, SPEED,TOWARD (m/s, degrees clockwise from north).
    #[arg(long, value_name = "SPEED,TOWARD")]
    wind: Option<String>,
    /// With --vehicles mavlink: gusts' standard deviation, m/s.
    #[arg(long, value_name = "M/S", default_value_t = 0.0)]
    gust: f64,
    /// With --vehicles mavlink: the GPS's horizontal error, standard deviation, m.
    #[arg(long, value_name = "M", default_value_t = 0.0)]
    gps_noise: f64,
    /// With --vehicles mavlink: seed of the wind and the noise.
    #[arg(long, default_value_t = 1)]
    weather_seed: u64,
}

impl VehicleArgs {
    /// The autopilots to simulate, or none (`--vehicles simulated`); what cannot work together
    /// refused by name.
    pub fn autopilots(
        &self,
        clock: ClockSpec,
        stalls: &[VehicleStall],
        agent: Option<&Path>,
    ) -> Result<Option<sim::Autopilots>> {
        if self.vehicles == Vehicles::Simulated {
            return Ok(None);
        }
        if clock == ClockSpec::Virtual {
            bail!("--vehicles mavlink needs a scaled or real clock (a vehicle takes the time it takes): give --clock scaled:K or --clock real");
        }
        if !stalls.is_empty() {
            bail!("--stall holds up the agents' built-in vehicle; with --vehicles mavlink an autopilot's faults are the vehicle simulator's (agcvg-vehicle-sim --fault)");
        }
        for (name, v, zero_ok) in [
            ("--acceptance-radius", self.acceptance_radius, false),
            ("--altitude", self.altitude.unwrap_or(1.0), false),
            ("--gust", self.gust, true),
            ("--gps-noise", self.gps_noise, true),
        ] {
            if !(v.is_finite() && (v > 0.0 || zero_ok && v == 0.0)) {
                bail!(
                    "{name} must be a {} number, got {v}",
                    if zero_ok { "non-negative" } else { "positive" }
                );
            }
        }
        if let Some(w) = &self.wind {
            let ok = w.split_once(',').is_some_and(|(a, b)| {
                [a, b]
                    .iter()
                    .all(|x| x.trim().parse::<f64>().is_ok_and(f64::is_finite))
            });
            if !ok {
                bail!("--wind must be SPEED,TOWARD (m/s, degrees clockwise from north), got `{w}`");
            }
        }
        let simulator = match &self.vehicle_sim {
            Some(p) => p.clone(),
            None => {
                sim::default_simulator(&agent.map_or_else(sim::default_agent, Path::to_path_buf))
            }
        };
        if simulator.components().count() > 1 && !simulator.is_file() {
            bail!(
                "{}: no agcvg-vehicle-sim binary there (build it, or give --vehicle-sim PATH)",
                simulator.display()
            );
        }
        Ok(Some(sim::Autopilots {
            firmware: self.firmware.clone(),
            simulator,
            acceptance_radius: self.acceptance_radius,
            altitude: self.altitude,
            wind: self.wind.clone(),
            gust: self.gust,
            gps_noise: self.gps_noise,
            seed: self.weather_seed,
            uav_faults: Vec::new(),
        }))
    }
}
