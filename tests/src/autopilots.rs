//! The harness on the MAVLink backend: each vehicle's agent (a task of the test's process, as
//! [`crate::Agent`]) guides an `agcvg-vehicle-sim` process over UDP on loopback, exactly as the
//! agent binary does with `--autopilot` (the backend is built by [`VehicleArgs::backend`]).
//! The copter's simulator rides on the rover's pad between sorties (`--carrier`, `--mirror`),
//! both boot at one home, which is the mission's launch point.

use agcvg_agent::{ClockSpec, VehicleArgs, VehicleBackend};
use agcvg_shared::autopilot::Firmware;
use anyhow::{anyhow, Context, Result};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};

/// Where both simulators boot (latitude, longitude, metres above mean sea level), and the
/// mission's launch point.
pub const HOME: (f64, f64, f64) = (47.397742, 8.545594, 488.0);

/// A simulated autopilot: an `agcvg-vehicle-sim` process, killed when dropped.
pub struct Simulator {
    child: Child,
    /// The agent's side of its link (`udpin:127.0.0.1:PORT`).
    pub link: String,
}

impl Drop for Simulator {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The `agcvg-vehicle-sim` binary built beside this test's executable (`target/<profile>/`).
pub fn simulator_bin() -> Result<PathBuf> {
    let exe = std::env::current_exe()?;
    let dir = exe
        .parent()
        .and_then(|d| {
            if d.ends_with("deps") {
                d.parent()
            } else {
                Some(d)
            }
        })
        .context("the test executable has no folder")?;
    let bin = dir.join("agcvg-vehicle-sim");
    if bin.is_file() {
        Ok(bin)
    } else {
        Err(anyhow!(
            "{}: not built (cargo build -p agcvg-vehicle-sim, or cargo test --workspace)",
            bin.display()
        ))
    }
}

fn port() -> Result<u16> {
    agcvg_station::ports::loopback_port().map_err(anyhow::Error::msg)
}

/// The two simulators of a team of `firmware` at `scale` simulated seconds a wall second: the
/// rover, and the copter on its pad with a battery of `battery` s of flight charged in
/// `recharge` s (the scenario's), each given `copter` and `rover` more arguments (rehearsal
/// faults, wind). Their logs go to `logs` (`rover.log`, `copter.log`).
pub fn team(
    firmware: Firmware,
    scale: f64,
    (battery, recharge): (f64, f64),
    rover: &[&str],
    copter: &[&str],
    logs: &std::path::Path,
) -> Result<(Simulator, Simulator)> {
    let bin = simulator_bin()?;
    let (pad, ugv, uav) = (port()?, port()?, port()?);
    let start = |kind: &str, p: u16, extra: Vec<String>| -> Result<Simulator> {
        let child = Command::new(&bin)
            .args(["--firmware", firmware.name(), "--kind", kind])
            .args(["--fix-after", "1", "--time-scale", &scale.to_string()])
            .args(["--home", &format!("{},{},{}", HOME.0, HOME.1, HOME.2)])
            .args(["--link", &format!("udpout:127.0.0.1:{p}")])
            .args(extra)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(logs.join(format!("{kind}.log")))?)
            .spawn()
            .with_context(|| format!("{}", bin.display()))?;
        Ok(Simulator {
            child,
            link: format!("udpin:127.0.0.1:{p}"),
        })
    };
    let own = |a: &[&str]| a.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    let rover_sim = start(
        "rover",
        ugv,
        [
            vec!["--mirror".into(), format!("udpout:127.0.0.1:{pad}")],
            own(rover),
        ]
        .concat(),
    )?;
    let copter_sim = start(
        "copter",
        uav,
        [
            vec!["--carrier".into(), format!("udpin:127.0.0.1:{pad}")],
            own(&[
                "--battery",
                &battery.to_string(),
                "--recharge",
                &recharge.to_string(),
            ]),
            own(copter),
        ]
        .concat(),
    )?;
    Ok((rover_sim, copter_sim))
}

/// The agent's backend on simulator `sim`: found, checked to be `firmware`, ready (a fix,
/// home), guided from [`HOME`] at `altitude` m with an acceptance radius of `radius` m.
pub async fn backend(
    sim: &Simulator,
    firmware: Firmware,
    altitude: f64,
    radius: f64,
    clock: &ClockSpec,
) -> Result<Box<dyn VehicleBackend>> {
    let args = VehicleArgs {
        autopilot: Some(firmware),
        vehicle_link: Some(sim.link.clone()),
        origin: Some(format!("{},{}", HOME.0, HOME.1)),
        altitude,
        acceptance_radius: Some(radius),
        max_speed: None,
        battery_floor: 0.0,
        autopilot_wait: 30.0,
    };
    args.backend(&[], clock).await.map_err(anyhow::Error::msg)
}
