//! Rehearsal faults, as `--fault` gives them: what a real autopilot does to a companion
//! computer now and then. Times are seconds since the simulator booted.

use std::str::FromStr;

/// A command the autopilot can be told to refuse.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Refusable {
    /// `MAV_CMD_COMPONENT_ARM_DISARM` (arming).
    Arm,
    /// `MAV_CMD_NAV_TAKEOFF`.
    Takeoff,
    /// A mode change (`SET_MODE`, `MAV_CMD_DO_SET_MODE`).
    Mode,
    /// `MAV_CMD_DO_REPOSITION`.
    Reposition,
}

/// One rehearsal fault.
#[derive(Clone, Debug, PartialEq)]
pub enum Fault {
    /// `silent@T:S`: from T, nothing goes out and nothing is heard for S seconds (a serial
    /// link that drops, an autopilot that reboots).
    Silent { at: f64, seconds: f64 },
    /// `refuse:WHAT[:N]`: the next N (default 1) commands of a kind (arm, takeoff, mode,
    /// reposition) are refused with the firmware's result code and a status text.
    Refuse { what: Refusable, times: u32 },
    /// `drain@T:F`: from T the battery drains F times faster than the model says.
    Drain { at: f64, factor: f64 },
    /// `gust@T:S:SPEED:TOWARD`: from T, for S seconds, a gust of SPEED m/s toward TOWARD
    /// degrees (clockwise from north) pushes the vehicle.
    Gust {
        at: f64,
        seconds: f64,
        speed: f64,
        toward: f64,
    },
    /// `rtl@T`: the autopilot's own failsafe switches to RTL at T.
    Rtl { at: f64 },
    /// `land@T`: the autopilot's own failsafe lands where it is at T.
    Land { at: f64 },
    /// `pilot@T:S`: a pilot takes over at T (the firmware's pilot mode: ArduPilot Copter
    /// ALT_HOLD, PX4 POSCTL, a rover's MANUAL), holds the vehicle where it is for S seconds,
    /// then hands it back (ArduPilot GUIDED, PX4 Hold).
    Pilot { at: f64, seconds: f64 },
}

impl Fault {
    /// When it strikes (a refusal waits for its command).
    pub fn at(&self) -> Option<f64> {
        match *self {
            Fault::Silent { at, .. }
            | Fault::Drain { at, .. }
            | Fault::Gust { at, .. }
            | Fault::Rtl { at }
            | Fault::Land { at }
            | Fault::Pilot { at, .. } => Some(at),
            Fault::Refuse { .. } => None,
        }
    }
}

fn number(field: &str, s: &str) -> Result<f64, String> {
    let v: f64 = s
        .parse()
        .map_err(|_| format!("{field} must be a number, got {s:?}"))?;
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(format!("{field} must be a finite number >= 0, got {s}"))
    }
}

impl FromStr for Fault {
    type Err = String;

    fn from_str(s: &str) -> Result<Fault, String> {
        let (name, rest) = match s.split_once(['@', ':']) {
            Some((n, r)) => (n, r),
            None => (s, ""),
        };
        let args: Vec<&str> = if rest.is_empty() {
            Vec::new()
        } else {
            rest.split(':').collect()
        };
        let need = |n: usize, form: &str| {
            if args.len() == n {
                Ok(())
            } else {
                Err(format!("fault {s:?}: expected {form}"))
            }
        };
        match name {
            "silent" => {
                need(2, "silent@T:SECONDS")?;
                Ok(Fault::Silent {
                    at: number("T", args[0])?,
                    seconds: number("SECONDS", args[1])?,
                })
            }
            "refuse" => {
                if args.is_empty() || args.len() > 2 {
                    return Err(format!("fault {s:?}: expected refuse:arm|takeoff|mode|reposition[:N]"));
                }
                let what = match args[0] {
                    "arm" => Refusable::Arm,
                    "takeoff" => Refusable::Takeoff,
                    "mode" => Refusable::Mode,
                    "reposition" => Refusable::Reposition,
                    other => {
                        return Err(format!(
                            "fault {s:?}: {other:?} is not arm, takeoff, mode or reposition"
                        ))
                    }
                };
                let times = match args.get(1) {
                    Some(n) => n
                        .parse()
                        .map_err(|_| format!("fault {s:?}: N must be a whole number"))?,
                    None => 1,
                };
                Ok(Fault::Refuse { what, times })
            }
            "drain" => {
                need(2, "drain@T:FACTOR")?;
                Ok(Fault::Drain {
                    at: number("T", args[0])?,
                    factor: number("FACTOR", args[1])?,
                })
            }
            "gust" => {
                need(4, "gust@T:SECONDS:SPEED:TOWARD")?;
                Ok(Fault::Gust {
                    at: number("T", args[0])?,
                    seconds: number("SECONDS", args[1])?,
                    speed: number("SPEED", args[2])?,
                    toward: number("TOWARD", args[3])?,
                })
            }
            "rtl" => {
                need(1, "rtl@T")?;
                Ok(Fault::Rtl {
                    at: number("T", args[0])?,
                })
            }
            "land" => {
                need(1, "land@T")?;
                Ok(Fault::Land {
                    at: number("T", args[0])?,
                })
            }
            "pilot" => {
                need(2, "pilot@T:SECONDS")?;
                Ok(Fault::Pilot {
                    at: number("T", args[0])?,
                    seconds: number("SECONDS", args[1])?,
                })
            }
            other => Err(format!(
                "unknown fault {other:?}: silent@T:S, refuse:WHAT[:N], drain@T:F, gust@T:S:SPEED:TOWARD, rtl@T, land@T or pilot@T:S"
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn faults_read_as_the_help_writes_them() {
        assert_eq!(
            "silent@30:5".parse::<Fault>(),
            Ok(Fault::Silent {
                at: 30.0,
                seconds: 5.0
            })
        );
        assert_eq!(
            "refuse:arm".parse::<Fault>(),
            Ok(Fault::Refuse {
                what: Refusable::Arm,
                times: 1
            })
        );
        assert_eq!(
            "refuse:takeoff:3".parse::<Fault>(),
            Ok(Fault::Refuse {
                what: Refusable::Takeoff,
                times: 3
            })
        );
        assert_eq!("rtl@12.5".parse::<Fault>(), Ok(Fault::Rtl { at: 12.5 }));
        assert_eq!(
            "pilot@40:20".parse::<Fault>(),
            Ok(Fault::Pilot {
                at: 40.0,
                seconds: 20.0
            })
        );
        assert!("gust@1:2:3"
            .parse::<Fault>()
            .unwrap_err()
            .contains("gust@T:SECONDS:SPEED:TOWARD"));
        assert!("refuse:fly"
            .parse::<Fault>()
            .unwrap_err()
            .contains("\"fly\""));
        assert!("drain@-1:2".parse::<Fault>().unwrap_err().contains(">= 0"));
        assert!("boom"
            .parse::<Fault>()
            .unwrap_err()
            .contains("unknown fault"));
    }
}
