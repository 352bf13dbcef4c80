//! `sim --vehicles mavlink`: every team flies on two simulated autopilots instead of the agents'
//! built-in vehicle. Each team gets two `agcvg-vehicle-sim` processes (a rover that sends its
//! position to the copter's simulator, and a copter that rides on its pad between sorties), UDP
//! on loopback, and its agents run `--autopilot` on them, as `station/tests/autopilots.rs`
//! wires one team by hand. Every simulated world is its own, so all boot at one home.

use super::teams::Team;
use super::SimError;
use agcvg_shared::VehicleKind;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use tokio::process::{Child, Command};

/// Where every simulator boots (PX4 SITL's default home), and the missions' launch point.
pub const HOME: &str = "47.397742,8.545594";

/// How the teams' autopilots are simulated.
#[derive(Clone, Debug)]
pub struct Autopilots {
    /// The firmware both simulators play and the agents name: `px4` or `ardupilot`.
    pub firmware: String,
    /// The `agcvg-vehicle-sim` binary.
    pub simulator: PathBuf,
    /// The agents' acceptance radius, m (also the record's position tolerance).
    pub acceptance_radius: f64,
    /// The UAV's flight altitude, m above its take-off point; none: each scenario's `[uav]
    /// altitude` (3 m without one), the height its take-off and landing times are for.
    pub altitude: Option<f64>,
    /// Mean wind, `SPEED,TOWARD` (m/s, degrees clockwise from north), none: calm.
    pub wind: Option<String>,
    /// Gusts' standard deviation, m/s.
    pub gust: f64,
    /// GPS horizontal error's standard deviation, m.
    pub gps_noise: f64,
    /// Seed of the wind and the noise (each vehicle's simulator gets its own from it).
    pub seed: u64,
    /// Rehearsal faults of every UAV's simulator (`agcvg-vehicle-sim --fault`, such as
    /// `pilot@120:30`): the chaos campaign's autopilot faults; none in `sim`.
    pub uav_faults: Vec<String>,
}

/// The UAV's flight altitude where neither `--altitude` nor the scenario's `[uav] altitude`
/// gives one, m (the scenario's default, docs/scenario.md).
pub const DEFAULT_ALTITUDE: f64 = 3.0;

/// Seconds a take-off or a landing may last beyond the model's in the record (the autopilot's
/// own climb and descent, its arming): the record's time tolerance.
pub const TIME_TOLERANCE_S: f64 = 5.0;

/// The copter simulators' own battery failsafe, percent of the pack (a landing below it; PX4's
/// `BAT_EMERGEN_THR` default): the scenario's battery is the flight down to it.
pub const BATTERY_FLOOR_PCT: f64 = 5.0;

/// The `agcvg-vehicle-sim` next to `agent`, else the one on `PATH`.
pub fn default_simulator(agent: &Path) -> PathBuf {
    let sibling = agent.with_file_name("agcvg-vehicle-sim");
    match sibling.is_file() {
        true => sibling,
        false => PathBuf::from("agcvg-vehicle-sim"),
    }
}

/// The simulators of every team, running: killed when dropped (and each ends by itself when
/// this process ends however it ends: its standard input closes).
pub(crate) struct Simulators {
    children: Vec<(String, Child)>,
    /// Each vehicle's agent arguments: the firmware, the link to its simulator, the frame.
    pub(crate) agent_args: BTreeMap<String, Vec<String>>,
}

impl Simulators {
    /// Starts two simulators per team, time scaled by `scale` (the agents' clock rate), their
    /// logs in `logs` (`<vehicle>.autopilot.log`).
    pub(crate) fn start(
        a: &Autopilots,
        teams: &[Team],
        scale: f64,
        logs: &Path,
    ) -> Result<Simulators, SimError> {
        std::fs::create_dir_all(logs).map_err(|source| SimError::Io {
            path: logs.to_path_buf(),
            source,
        })?;
        let mut sims = Simulators {
            children: Vec::new(),
            agent_args: BTreeMap::new(),
        };
        let port = || crate::ports::loopback_port().map_err(SimError::Autopilots);
        for (n, team) in teams.iter().enumerate() {
            let (Some(uav), Some(ugv)) = (
                team.plan.vehicle(VehicleKind::Uav),
                team.plan.vehicle(VehicleKind::Ugv),
            ) else {
                continue;
            };
            let (uav_port, ugv_port, pad) = (port()?, port()?, port()?);
            let seed = a.seed.wrapping_add(2 * n as u64);
            let rover = ["--mirror".to_string(), format!("udpout:127.0.0.1:{pad}")];
            sims.spawn(a, &ugv.id, "rover", ugv_port, scale, seed, &rover, logs)?;
            // The scenario's battery is the flight down to the copter's own battery failsafe
            // (`BATTERY_FLOOR_PCT`, where the simulator lands by itself, as PX4 does by
            // default), as a field team sets `[uav] battery`: the pack holds that much more,
            // charges in the pad's time, and the agent counts a reading of the failsafe's level
            // as empty. What the autopilot reports is then the model's battery as a real vehicle
            // drains it, and the agent's failsafe counts it where it reads lower. Before, the
            // pack was the scenario's battery, and a plan without a reserve (the paper's) ran
            // into the copter's own landing at 5%: campus' second sortie came down 15 s short.
            let u = &team.plan.params.uav;
            let floor = BATTERY_FLOOR_PCT / 100.0;
            let mut copter = vec![
                "--carrier".to_string(),
                format!("udpin:127.0.0.1:{pad}"),
                "--battery".into(),
                (u.battery / (1.0 - floor)).to_string(),
                "--battery-critical".into(),
                BATTERY_FLOOR_PCT.to_string(),
                "--recharge".into(),
                (u.recharge / (1.0 - floor)).to_string(),
            ];
            for f in &a.uav_faults {
                copter.extend(["--fault".to_string(), f.clone()]);
            }
            sims.spawn(
                a,
                &uav.id,
                "copter",
                uav_port,
                scale,
                seed + 1,
                &copter,
                logs,
            )?;
            for (v, p) in [(&uav.id, uav_port), (&ugv.id, ugv_port)] {
                let mut args = vec![
                    "--autopilot".to_string(),
                    a.firmware.clone(),
                    "--vehicle-link".into(),
                    format!("udpin:127.0.0.1:{p}"),
                    "--origin".into(),
                    HOME.into(),
                    "--acceptance-radius".into(),
                    a.acceptance_radius.to_string(),
                ];
                if *v == uav.id {
                    args.extend(["--battery-floor".to_string(), BATTERY_FLOOR_PCT.to_string()]);
                }
                if *v == uav.id {
                    // Before, 10 m whatever the scenario: field-trial-small's landings from 10 m
                    // took 10 s where its model (3 m) says 4 s, 6 s more in the air a sortie.
                    let altitude = a.altitude.or(u.altitude).unwrap_or(DEFAULT_ALTITUDE);
                    args.extend(["--altitude".to_string(), altitude.to_string()]);
                }
                sims.agent_args.insert(v.clone(), args);
            }
        }
        Ok(sims)
    }

    /// One simulator of `kind` for vehicle `vehicle`, sending to the agent's `port`.
    #[allow(clippy::too_many_arguments)]
    fn spawn(
        &mut self,
        a: &Autopilots,
        vehicle: &str,
        kind: &str,
        port: u16,
        scale: f64,
        seed: u64,
        extra: &[String],
        logs: &Path,
    ) -> Result<(), SimError> {
        let log = logs.join(format!("{vehicle}.autopilot.log"));
        let err = std::fs::File::create(&log).map_err(|source| SimError::Io {
            path: log.clone(),
            source,
        })?;
        // Position reports 10 times a mission second up to the simulator's 100 a wall second:
        // at a scaled clock the acceptance radius is judged on reports as dense as the field's.
        let rate = (10.0 * scale).clamp(10.0, 100.0);
        let mut cmd = Command::new(&a.simulator);
        cmd.args([
            "--firmware",
            &a.firmware,
            "--kind",
            kind,
            "--fix-after",
            "1",
        ])
        .args(["--home", &format!("{HOME},488")])
        .args(["--time-scale", &scale.to_string()])
        .args(["--rate", &rate.to_string()])
        .args(["--link", &format!("udpout:127.0.0.1:{port}")])
        .args(["--seed", &seed.to_string()])
        .args(["--gust", &a.gust.to_string()])
        .args(["--gps-noise", &a.gps_noise.to_string()])
        .args(
            a.wind
                .iter()
                .flat_map(|w| ["--wind".to_string(), w.clone()]),
        )
        .args(extra)
        .arg("--supervised")
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(err)
        .process_group(0)
        .kill_on_drop(true);
        let child = cmd.spawn().map_err(|source| SimError::Io {
            path: a.simulator.clone(),
            source,
        })?;
        tracing::info!(
            vehicle,
            kind,
            pid = child.id(),
            port,
            "simulated autopilot started"
        );
        self.children.push((vehicle.to_string(), child));
        Ok(())
    }

    /// Stops every simulator (after the agents stopped), reaping each; one that died during the
    /// run is said.
    pub(crate) async fn stop(mut self) {
        for (vehicle, child) in &mut self.children {
            if let Ok(Some(status)) = child.try_wait() {
                tracing::warn!(vehicle = %vehicle, %status, "its simulated autopilot had exited during the run");
                continue;
            }
            let _ = child.start_kill();
            let _ = child.wait().await;
        }
    }
}
