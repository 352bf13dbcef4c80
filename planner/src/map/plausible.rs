//! Values a scenario may give but no vehicle has: each is planned as given (the model does not
//! care), and said as a warning so a typo (`speed = 500`) is seen before a plan is flown.

use super::world::World;

/// Fastest cruise of a coverage multirotor or fixed wing that we call plausible, m/s (144 km/h).
const UAV_SPEED: f64 = 40.0;
/// Fastest UGV we call plausible, m/s (108 km/h).
const UGV_SPEED: f64 = 30.0;
/// Longest flight on one pack we call plausible, s (3 h).
const BATTERY: f64 = 3.0 * 3600.0;

impl World {
    /// What in this scenario no real vehicle does, one sentence each naming the key (empty when
    /// nothing is implausible).
    pub fn implausible(&self) -> Vec<String> {
        let (u, g) = (&self.file.uav, &self.file.ugv);
        let (w, h) = self.grid.extent();
        let mut out = Vec::new();
        if u.speed > UAV_SPEED {
            out.push(format!(
                "[uav] speed = {} m/s ({:.0} km/h): faster than any coverage UAV we know ({UAV_SPEED} m/s)",
                u.speed,
                u.speed * 3.6
            ));
        }
        if g.speed > UGV_SPEED {
            out.push(format!(
                "[ugv] speed = {} m/s ({:.0} km/h): faster than a ground vehicle covers ground ({UGV_SPEED} m/s)",
                g.speed,
                g.speed * 3.6
            ));
        }
        if g.speed > u.speed {
            out.push(format!(
                "[ugv] speed = {} m/s is above [uav] speed = {} m/s: the UGV outruns the UAV it carries",
                g.speed, u.speed
            ));
        }
        if u.battery > BATTERY {
            out.push(format!(
                "[uav] battery = {} s ({:.1} h): longer than a battery-powered flight ({:.0} h)",
                u.battery,
                u.battery / 3600.0,
                BATTERY / 3600.0
            ));
        }
        let across = w.hypot(h);
        if u.speed > 0.0 && across / u.speed < 1.0 {
            out.push(format!(
                "[uav] speed = {} m/s crosses the whole {w:.0} m x {h:.0} m map in {:.2} s",
                u.speed,
                across / u.speed
            ));
        }
        if u.footprint > w.max(h) {
            out.push(format!(
                "[uav] footprint = {} m is wider than the map ({w:.0} m x {h:.0} m)",
                u.footprint
            ));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_typo_in_the_speed_is_said_and_a_shipped_scenario_is_not() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
        let mut w = crate::World::load(&dir.join("field-trial-small/scenario.toml")).unwrap();
        assert_eq!(w.implausible(), Vec::<String>::new());
        w.file.uav.speed = 500.0;
        let said = w.implausible();
        assert!(
            said.iter().any(|s| s.contains("[uav] speed = 500")),
            "{said:?}"
        );
        for name in [
            "campus",
            "coastline",
            "disconnected-ponds",
            "field-trial-large",
            "lake-and-shore",
            "large-farm",
            "orchard",
            "overlapping-fields",
            "river",
            "rotated-farm",
            "satellite",
        ] {
            let w = crate::World::load(&dir.join(name).join("scenario.toml")).unwrap();
            assert_eq!(w.implausible(), Vec::<String>::new(), "{name}");
        }
    }
}
