//! The time and energy model of docs/model.md, the one used by the planner's schedule,
//! the validator, the simulator and the agents.
//!
//! The battery is counted in seconds of flight: full is `battery` (T). Airborne, it drains one
//! second per second, take-off and landing included; docked, it charges linearly from empty to full
//! in `recharge` seconds (0 means an instant battery swap).

use crate::scenario::ScenarioFile;
use serde::{Deserialize, Serialize};

/// The numbers of the model, taken from a scenario.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct EnergyModel {
    /// `T`: seconds of flight per charge, take-off and landing included.
    pub battery: f64,
    /// `t_off`, seconds.
    pub takeoff: f64,
    /// `t_lnd`, seconds.
    pub landing: f64,
    /// Seconds docked from empty to full.
    pub recharge: f64,
    /// `nu_a`, m/s.
    pub uav_speed: f64,
    /// `nu_g`, m/s.
    pub ugv_speed: f64,
}

/// Why a scenario's numbers admit no sortie at all.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// Take-off and landing alone use the whole battery.
    #[error("uav.battery = {battery} s leaves no flight time after take-off ({takeoff} s) and landing ({landing} s)")]
    NoFlightTime {
        /// T.
        battery: f64,
        /// t_off.
        takeoff: f64,
        /// t_lnd.
        landing: f64,
    },
}

/// Slack used when comparing times of the model, seconds.
pub const TIME_EPS: f64 = 1e-6;

impl EnergyModel {
    /// The model of a scenario.
    pub fn from_scenario(s: &ScenarioFile) -> Self {
        EnergyModel {
            battery: s.uav.battery,
            takeoff: s.uav.takeoff,
            landing: s.uav.landing,
            recharge: s.uav.recharge,
            uav_speed: s.uav.speed,
            ugv_speed: s.ugv.speed,
        }
    }

    /// The model the planner plans with: the battery less `[uav] reserve`, charging at the
    /// same rate (so a planned level is the real level less the reserve, always).
    pub fn planning(s: &ScenarioFile) -> Self {
        let m = EnergyModel::from_scenario(s);
        let reserve = s.uav.reserve.unwrap_or(0.0).clamp(0.0, m.battery);
        if reserve == 0.0 {
            return m;
        }
        let battery = m.battery - reserve;
        EnergyModel {
            battery,
            recharge: m.recharge * battery / m.battery,
            ..m
        }
    }

    /// Flight time left for moving in one sortie: `T - t_off - t_lnd`.
    pub fn flight_budget(&self) -> Result<f64, ModelError> {
        let b = self.battery - self.takeoff - self.landing;
        if b > 0.0 {
            Ok(b)
        } else {
            Err(ModelError::NoFlightTime {
                battery: self.battery,
                takeoff: self.takeoff,
                landing: self.landing,
            })
        }
    }

    /// Battery level after `seconds` docked, starting from `level`.
    pub fn charged(&self, level: f64, seconds: f64) -> f64 {
        if self.recharge <= 0.0 {
            return self.battery;
        }
        (level + seconds * self.battery / self.recharge).min(self.battery)
    }

    /// Seconds docked to go from `level` to full.
    pub fn time_to_full(&self, level: f64) -> f64 {
        if self.recharge <= 0.0 {
            return 0.0;
        }
        ((self.battery - level).max(0.0) / self.battery) * self.recharge
    }

    /// Seconds the UAV needs to fly `distance` metres.
    pub fn uav_time(&self, distance: f64) -> f64 {
        distance / self.uav_speed
    }

    /// Seconds the UGV needs to drive `distance` metres.
    pub fn ugv_time(&self, distance: f64) -> f64 {
        distance / self.ugv_speed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model(recharge: f64) -> EnergyModel {
        EnergyModel {
            battery: 100.0,
            takeoff: 5.0,
            landing: 5.0,
            recharge,
            uav_speed: 2.0,
            ugv_speed: 1.0,
        }
    }

    #[test]
    fn battery_swap_is_instant() {
        assert_eq!(model(0.0).time_to_full(0.0), 0.0);
        assert_eq!(model(0.0).charged(10.0, 0.0), 100.0);
    }

    #[test]
    fn charging_is_linear_and_saturates() {
        let m = model(200.0);
        assert!((m.time_to_full(50.0) - 100.0).abs() < 1e-12);
        assert!((m.charged(50.0, 50.0) - 75.0).abs() < 1e-12);
        assert_eq!(m.charged(50.0, 1e6), 100.0);
    }

    #[test]
    fn takeoff_and_landing_using_the_battery_leave_no_budget() {
        let mut m = model(0.0);
        m.battery = 10.0;
        assert!(m.flight_budget().is_err());
    }
}
