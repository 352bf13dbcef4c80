//! What the autopilot says about itself: the heartbeat, the position (fast), battery, landed
//! state and GPS fix (1 Hz), home, and its status texts.

use super::Autopilot;
use crate::firmware::Behaviour;
use mavlink::dialects::ardupilotmega::*;

impl Autopilot {
    /// The heartbeat.
    pub fn heartbeat(&self) -> MavMessage {
        let mut base = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            | MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED;
        if self.armed {
            base |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
        }
        if matches!(
            self.mode.behaviour,
            Behaviour::Guided
                | Behaviour::Hold
                | Behaviour::Takeoff
                | Behaviour::Land
                | Behaviour::Rtl
        ) {
            base |= MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED;
        }
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: self.mode.custom,
            mavtype: crate::firmware::mavtype(self.cfg.kind),
            autopilot: crate::firmware::autopilot(self.cfg.firmware),
            base_mode: base,
            system_status: if self.body.battery < 0.05 && !self.body.landed {
                MavState::MAV_STATE_CRITICAL
            } else if self.armed {
                MavState::MAV_STATE_ACTIVE
            } else {
                MavState::MAV_STATE_STANDBY
            },
            mavlink_version: 3,
        })
    }

    /// The fast telemetry: the position (`GLOBAL_POSITION_INT`), as the GPS sees it; `dt` is
    /// the time since the last.
    pub fn position(&mut self, dt: f64) -> MavMessage {
        let (x, y) = self.body.reported(dt);
        let (lat, lon) = self.frame.to_lat_lon(x, y);
        let v = self.body.v;
        let hdg = if v.0.hypot(v.1) > 0.1 {
            (v.0.atan2(v.1).to_degrees().rem_euclid(360.0) * 100.0) as u16
        } else {
            u16::MAX
        };
        MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
            time_boot_ms: (self.t * 1000.0) as u32,
            lat: (lat * 1e7).round() as i32,
            lon: (lon * 1e7).round() as i32,
            alt: ((self.cfg.home.2 + self.body.z) * 1000.0).round() as i32,
            relative_alt: (self.body.z * 1000.0).round() as i32,
            vx: (v.1 * 100.0) as i16,
            vy: (v.0 * 100.0) as i16,
            vz: (-v.2 * 100.0) as i16,
            hdg,
        })
    }

    /// The slow telemetry (1 Hz): battery, landed state, GPS fix.
    pub fn status(&self) -> Vec<MavMessage> {
        let pct = (self.body.battery * 100.0).round() as i8;
        let volts = (3.5 + 0.7 * self.body.battery) * 4.0;
        let gps = MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_GPS;
        let health = if self.has_fix() {
            gps
        } else {
            MavSysStatusSensor::empty()
        };
        let mut voltages = [u16::MAX; 10];
        voltages[0] = (volts * 1000.0) as u16;
        vec![
            MavMessage::SYS_STATUS(SYS_STATUS_DATA {
                onboard_control_sensors_present: gps,
                onboard_control_sensors_enabled: gps,
                onboard_control_sensors_health: health,
                voltage_battery: (volts * 1000.0) as u16,
                current_battery: -1,
                battery_remaining: pct,
                ..SYS_STATUS_DATA::DEFAULT
            }),
            MavMessage::BATTERY_STATUS(BATTERY_STATUS_DATA {
                voltages,
                current_battery: -1,
                current_consumed: -1,
                energy_consumed: -1,
                temperature: i16::MAX,
                battery_remaining: pct,
                time_remaining: (self.body.battery * self.body.params().battery_s
                    / self.body.params().drain.max(1e-3)) as i32,
                ..BATTERY_STATUS_DATA::DEFAULT
            }),
            self.landed_state(),
            MavMessage::GPS_RAW_INT(GPS_RAW_INT_DATA {
                time_usec: (self.t * 1e6) as u64,
                fix_type: if self.has_fix() {
                    GpsFixType::GPS_FIX_TYPE_3D_FIX
                } else {
                    GpsFixType::GPS_FIX_TYPE_NO_FIX
                },
                satellites_visible: if self.has_fix() { 14 } else { 3 },
                eph: 80,
                epv: 120,
                ..GPS_RAW_INT_DATA::DEFAULT
            }),
        ]
    }

    /// `EXTENDED_SYS_STATE`: the landed state (undefined on a rover).
    pub fn landed_state(&self) -> MavMessage {
        let landed = if !self.copter() {
            MavLandedState::MAV_LANDED_STATE_UNDEFINED
        } else if self.body.landed {
            MavLandedState::MAV_LANDED_STATE_ON_GROUND
        } else if self.takeoff_to.is_some() {
            MavLandedState::MAV_LANDED_STATE_TAKEOFF
        } else if self.mode.behaviour == Behaviour::Land {
            MavLandedState::MAV_LANDED_STATE_LANDING
        } else {
            MavLandedState::MAV_LANDED_STATE_IN_AIR
        };
        MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
            vtol_state: MavVtolState::MAV_VTOL_STATE_UNDEFINED,
            landed_state: landed,
        })
    }

    /// `HOME_POSITION`.
    pub fn home_position(&self) -> MavMessage {
        let (lat, lon, alt) = self.cfg.home;
        MavMessage::HOME_POSITION(HOME_POSITION_DATA {
            latitude: (lat * 1e7).round() as i32,
            longitude: (lon * 1e7).round() as i32,
            altitude: (alt * 1000.0).round() as i32,
            q: [1.0, 0.0, 0.0, 0.0],
            ..HOME_POSITION_DATA::DEFAULT
        })
    }

    /// The status texts said since the last call.
    pub fn take_texts(&mut self) -> Vec<MavMessage> {
        std::mem::take(&mut self.texts)
            .into_iter()
            .map(|(severity, text)| {
                let text: String = text.chars().take(50).collect();
                MavMessage::STATUSTEXT(STATUSTEXT_DATA {
                    severity,
                    text: text.as_str().into(),
                    ..STATUSTEXT_DATA::DEFAULT
                })
            })
            .collect()
    }
}
