//! The agent's vehicle on its command line: the built-in simulated vehicle (the default), or a
//! PX4 or ArduPilot autopilot over MAVLink (`--autopilot`, `--vehicle-link` and the guidance
//! flags), connected and ready before the mission starts.

use super::mavlink::{Autopilot, Guidance, MavlinkVehicle};
use super::{SimulatedVehicle, VehicleBackend};
use crate::cli::Stall;
use crate::ClockSpec;
use agcvg_shared::autopilot::{Firmware, Kind};
use agcvg_shared::Point;
use std::time::Duration;

/// The vehicle flags of `agcvg-agent`.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct VehicleArgs {
    /// Drive a real (or simulated) autopilot over MAVLink instead of the built-in simulated
    /// vehicle: px4 or ardupilot (the heartbeat must say so). Needs --vehicle-link and
    /// --origin, and a wall clock (real or scaled:K, as fast as the autopilot's own clock).
    #[arg(long, value_name = "px4|ardupilot", requires_all = ["vehicle_link", "origin"])]
    pub autopilot: Option<Firmware>,
    /// The autopilot's MAVLink link, as rust-mavlink and pymavlink name them: udpin:0.0.0.0:14540
    /// (listen where SITL or a telemetry radio's bridge sends), udpout:HOST:PORT, tcpout:HOST:PORT
    /// (ArduPilot SITL: tcpout:127.0.0.1:5760), serial:DEVICE:BAUD (a flight controller's
    /// TELEM port: serial:/dev/ttyACM0:921600, serial:/dev/serial0:57600).
    #[arg(long, value_name = "LINK", requires = "autopilot")]
    pub vehicle_link: Option<String>,
    /// Latitude and longitude (degrees) of the mission's launch point, where both vehicles
    /// stand at the start (the first point of the plan, as `agcvg-planner export --origin`):
    /// the map frame's metres east and north of it go to the autopilot as latitude/longitude.
    #[arg(long, value_name = "LAT,LON", requires = "autopilot")]
    pub origin: Option<String>,
    /// The UAV's flight height above home, metres.
    #[arg(long, value_name = "M", default_value_t = 10.0)]
    pub altitude: f64,
    /// A track point is reached when the vehicle reports itself within this many metres of it
    /// (default: 1 for a copter, 0.5 for a rover).
    #[arg(long, value_name = "M")]
    pub acceptance_radius: Option<f64>,
    /// The fastest the agent asks the vehicle to go, m/s (a late vehicle catches up at most this
    /// fast; default: 12 for a copter, 3 for a rover).
    #[arg(long, value_name = "M/S")]
    pub max_speed: Option<f64>,
    /// The autopilot's own battery failsafe level, percent of its pack (PX4 `BAT_EMERGEN_THR`
    /// or `BAT_CRIT_THR` with a land or return action; ArduPilot `BATT_CRT_*` or `BATT_LOW_*`
    /// with its `BATT_FS_*_ACT`): the scenario's `[uav] battery` is the flight down to it, and
    /// a reading of this level counts as an empty battery. 0: the whole pack.
    #[arg(long, value_name = "PCT", default_value_t = 0.0)]
    pub battery_floor: f64,
    /// How long to wait for the autopilot's heartbeat and then for its GPS fix, seconds.
    #[arg(long, value_name = "S", default_value_t = 60.0)]
    pub autopilot_wait: f64,
}

impl VehicleArgs {
    /// The vehicle the executor drives: the simulated one (held up by `stalls`), or the
    /// autopilot, found, checked and ready.
    pub async fn backend(
        &self,
        stalls: &[Stall],
        clock: &ClockSpec,
    ) -> Result<Box<dyn VehicleBackend>, String> {
        let Some(firmware) = self.autopilot else {
            let sim = stalls
                .iter()
                .fold(SimulatedVehicle::at(Point::default()), |v, s| {
                    v.with_stall(s.t, s.seconds)
                });
            return Ok(Box::new(sim));
        };
        if !stalls.is_empty() {
            return Err("--stall holds up the simulated vehicle: not with --autopilot (the simulator's own --fault rehearses a vehicle held up)".into());
        }
        if matches!(clock, ClockSpec::Virtual) {
            return Err("--autopilot needs a wall clock (--clock real, or scaled:K as fast as the autopilot's own): a vehicle takes the time it takes".into());
        }
        let link = self
            .vehicle_link
            .as_deref()
            .ok_or("--autopilot needs --vehicle-link")?;
        let origin = parse_origin(self.origin.as_deref().ok_or("--autopilot needs --origin")?)?;
        for (flag, v) in [
            ("--altitude", Some(self.altitude)),
            ("--acceptance-radius", self.acceptance_radius),
            ("--max-speed", self.max_speed),
            ("--autopilot-wait", Some(self.autopilot_wait)),
        ] {
            if let Some(v) = v.filter(|v| !(v.is_finite() && *v > 0.0)) {
                return Err(format!("{flag} must be a positive number, got {v}"));
            }
        }
        if !(self.battery_floor.is_finite() && (0.0..100.0).contains(&self.battery_floor)) {
            return Err(format!(
                "--battery-floor must be a percentage from 0 up to (not including) 100, got {}",
                self.battery_floor
            ));
        }
        let wait = Duration::from_secs_f64(self.autopilot_wait);
        let ap = Autopilot::connect(link, Some(firmware), wait)
            .await
            .map_err(|e| e.to_string())?;
        ap.ready(wait).await.map_err(|e| e.to_string())?;
        let copter = ap.kind() == Kind::Copter;
        let g = Guidance {
            origin,
            altitude: self.altitude,
            radius: self
                .acceptance_radius
                .unwrap_or(if copter { 1.0 } else { 0.5 }),
            max_speed: self.max_speed.unwrap_or(if copter { 12.0 } else { 3.0 }),
            battery_floor: self.battery_floor / 100.0,
        };
        tracing::info!(
            link,
            radius = g.radius,
            max_speed = g.max_speed,
            altitude = g.altitude,
            "autopilot ready: the agent guides it"
        );
        Ok(Box::new(MavlinkVehicle::new(ap, g)?))
    }
}

/// `LAT,LON` in degrees.
fn parse_origin(s: &str) -> Result<(f64, f64), String> {
    let bad = || format!("--origin: expected LAT,LON in degrees (e.g. 47.3977,8.5456), got `{s}`");
    let (lat, lon) = s.split_once(',').ok_or_else(bad)?;
    let lat: f64 = lat.trim().parse().map_err(|_| bad())?;
    let lon: f64 = lon.trim().parse().map_err(|_| bad())?;
    if !((-90.0..=90.0).contains(&lat) && (-180.0..=180.0).contains(&lon)) {
        return Err(format!(
            "--origin {s}: not on the globe (latitude -90 to 90, longitude -180 to 180)"
        ));
    }
    Ok((lat, lon))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_origin_is_two_numbers_on_the_globe() {
        assert_eq!(parse_origin("47.5, 8.25"), Ok((47.5, 8.25)));
        assert!(parse_origin("47.5").unwrap_err().contains("LAT,LON"));
        assert!(parse_origin("95,8")
            .unwrap_err()
            .contains("not on the globe"));
        assert!(parse_origin("x,8").is_err());
    }
}
