//! The executor's vehicle on a MAVLink autopilot ([`MavlinkVehicle`]): each track point goes to
//! the autopilot in latitude/longitude (through `--origin`, the launch point), the vehicle heads
//! there while the executor waits for the point's planned time, and the point is reached when
//! the vehicle reports itself within the acceptance radius; the time it got there is the time
//! recorded, the position recorded is the one it reported. A point's mode is what the vehicle
//! does from there: `Takeoff` arms and takes off, `Landing` lands, `Docked` waits until the
//! autopilot says it is on the ground. A mode the agent did not ask for (the autopilot's own
//! failsafe, a pilot), or an autopilot silent for [`SILENT`], is a take-over
//! ([`VehicleBackend::taken_over`]): the command in hand fails with an error that says so, and
//! the executor commands nothing until the autopilot is heard in its guided mode again.

use super::{Autopilot, Landed, VehicleError};
use crate::clock::Clock;
use crate::vehicle::{Approach, Pending, VehicleBackend};
use agcvg_shared::autopilot::{Behaviour, Firmware, Kind};
use agcvg_shared::geodesy::LocalFrame;
use agcvg_shared::{Mode, Point, Takeover, TrackPoint};
use std::sync::Arc;
use std::time::Duration;

/// A copter this close above home's height (m), and still, stands on the pad.
const ON_PAD: f64 = 0.1;

/// A ground vehicle reporting a ground speed below this (m/s) has stopped.
const STOPPED: f64 = 0.1;

/// How long (wall clock) a ground vehicle is given to stop at a point it waits at.
const STOPPING: Duration = Duration::from_secs(10);

/// A copter is armed this long (wall clock) before its take-off is due, not earlier: both
/// firmwares disarm a copter left armed on the ground (PX4 `COM_DISARM_PRFLT`, ArduPilot
/// `DISARM_DELAY`, 10 s by default), and a pad charges a pack whose motors are off. Arming
/// takes a mode change and an arm command, each shown by a heartbeat that comes once a second.
const ARM_LEAD: Duration = Duration::from_secs(3);

/// An autopilot silent this long (wall clock) is a fault the agent reports.
pub const SILENT: Duration = Duration::from_secs(3);

/// How the agent guides the vehicle.
#[derive(Clone, Copy, Debug)]
pub struct Guidance {
    /// Latitude and longitude (degrees) of the mission's launch point (`--origin`).
    pub origin: (f64, f64),
    /// The UAV's flight height above home, m (`--altitude`).
    pub altitude: f64,
    /// A point is reached within this many metres of it (`--acceptance-radius`).
    pub radius: f64,
    /// The fastest the agent asks the vehicle to go, m/s (a late vehicle catches up at most
    /// this fast).
    pub max_speed: f64,
    /// The autopilot's own battery failsafe level, a fraction of its pack (`--battery-floor`):
    /// a reading is the part of the pack above it.
    pub battery_floor: f64,
}

/// A vehicle on a MAVLink autopilot, as the executor drives it.
pub struct MavlinkVehicle {
    ap: Autopilot,
    g: Guidance,
    frame: LocalFrame,
    /// The launch point in the map frame (at `g.origin`).
    launch: Point,
    clock: Option<Arc<dyn Clock>>,
    /// The point it was last sent to.
    target: Option<Point>,
    /// Where it was when it was sent there (the way it came).
    sent_from: Point,
    /// The point it must get onto, not only near ([`Approach::Onto`]).
    onto: Option<Point>,
    /// The speed it was last sent at, m/s.
    speed: Option<f64>,
    /// Armed by this agent since the last landing (the heartbeat that shows it lags by up to a
    /// second).
    armed: bool,
    /// A take-off was commanded and not yet done.
    taking_off: bool,
    /// In the air (taken off, not yet down).
    flying: bool,
    /// Where it is, map frame (its last report, or where it was told to be before any).
    at: Point,
    executed: Vec<TrackPoint>,
}

impl MavlinkVehicle {
    /// Guides the autopilot `ap` (found and ready: [`Autopilot::connect`], [`Autopilot::ready`]).
    pub fn new(ap: Autopilot, g: Guidance) -> Result<MavlinkVehicle, String> {
        let frame = LocalFrame::new(g.origin.0, g.origin.1)
            .ok_or_else(|| format!("--origin {},{}: not on the globe", g.origin.0, g.origin.1))?;
        let flying = matches!(ap.telemetry().landed, Landed::InAir);
        Ok(MavlinkVehicle {
            ap,
            g,
            frame,
            launch: Point::default(),
            clock: None,
            target: None,
            sent_from: Point::default(),
            onto: None,
            speed: None,
            armed: false,
            taking_off: false,
            flying,
            at: Point::default(),
            executed: Vec::new(),
        })
    }

    fn copter(&self) -> bool {
        self.ap.kind() == Kind::Copter
    }

    fn lat_lon(&self, p: Point) -> (f64, f64) {
        self.frame
            .to_lat_lon(p.x - self.launch.x, p.y - self.launch.y)
    }

    /// Where the vehicle reports itself, map frame.
    fn reported(&self) -> Option<Point> {
        let p = self.ap.telemetry().position?;
        let (x, y) = self.frame.to_local(p.lat, p.lon);
        Some(Point::new(x + self.launch.x, y + self.launch.y))
    }

    fn now(&self) -> f64 {
        self.clock.as_ref().map_or(0.0, |c| c.now())
    }

    /// Mission seconds per wall second.
    fn rate(&self) -> f64 {
        self.clock
            .as_ref()
            .map_or(1.0, |c| c.rate())
            .max(f64::MIN_POSITIVE)
    }

    /// The autopilot's own failsafe or a pilot took over, or it went silent: nothing more is
    /// commanded.
    fn in_charge(&self) -> Result<(), String> {
        if let Some(m) = self.ap.taken_over() {
            let mode = match m {
                Ok(m) => m.name.to_string(),
                Err(n) => format!("custom mode {n}"),
            };
            return Err(format!(
                "the autopilot took over (mode {mode}, which the agent did not ask for: its own failsafe or a pilot): the agent stops commanding it"
            ));
        }
        let silent = self.ap.silent_for();
        if silent >= SILENT {
            return Err(format!(
                "no heartbeat from the autopilot for {:.1} s: its link is silent",
                silent.as_secs_f64()
            ));
        }
        Ok(())
    }

    /// Takes off (arming first) and waits until it is at its height.
    async fn take_off(&mut self) -> Result<(), String> {
        if !self.taking_off {
            self.start_takeoff().await?;
        }
        self.ap
            .takeoff_done(self.g.altitude, Duration::from_secs(60))
            .await
            .map_err(explain)?;
        self.taking_off = false;
        self.flying = true;
        Ok(())
    }

    /// Arms, in the mode the agent guides it in (ArduPilot GUIDED, PX4 Hold: after a landing
    /// the autopilot stays in its landing mode, where both refuse to arm).
    async fn arm(&mut self) -> Result<(), String> {
        self.in_charge()?;
        let guided = match self.ap.firmware() {
            Firmware::Ardupilot => Behaviour::Guided,
            Firmware::Px4 => Behaviour::Hold,
        };
        self.ap.set_mode(guided).await.map_err(explain)?;
        self.ap.arm().await.map_err(explain)?;
        self.armed = true;
        Ok(())
    }

    /// Arms and commands the take-off, without waiting for the climb.
    async fn start_takeoff(&mut self) -> Result<(), String> {
        self.in_charge()?;
        if !self.armed {
            self.arm().await?;
        }
        self.ap
            .start_takeoff(self.g.altitude)
            .await
            .map_err(explain)?;
        self.taking_off = true;
        Ok(())
    }

    /// Sends it toward `p` (planned there at `p.t`) at `speed` (none: the speed that gets it
    /// there on time), within what the guidance allows.
    async fn send_to(&mut self, p: &TrackPoint, speed: Option<f64>) -> Result<(), String> {
        self.in_charge()?;
        let q = p.pos();
        let from = self.reported().unwrap_or(self.at);
        let left = p.t - self.now();
        let speed = match speed {
            Some(v) if v > 0.0 => v.min(self.g.max_speed),
            _ if left > 1e-3 => (from.dist(q) / left).clamp(0.05, self.g.max_speed),
            // Due already: as fast as it went last (the plan's), not faster.
            _ => self.speed.unwrap_or(self.g.max_speed),
        };
        self.speed = Some(speed);
        if !self.copter() && !self.armed {
            self.arm().await?;
        }
        let (lat, lon) = self.lat_lon(q);
        let height = if self.copter() { self.g.altitude } else { 0.0 };
        self.ap
            .go_to(lat, lon, height, speed)
            .await
            .map_err(explain)?;
        self.target = Some(q);
        self.sent_from = from;
        Ok(())
    }

    /// Whether a vehicle reported at `here` (going `speed` m/s) has reached `q`: within the
    /// acceptance radius, and (`onto`) past the line through `q` across the way it was sent
    /// there, or stopped (it stops on the point in its guided mode, short of it only by its
    /// position's error).
    fn reached(&self, here: Point, speed: f64, q: Point, onto: bool) -> bool {
        if here.dist(q) > self.g.radius {
            return false;
        }
        let (ax, ay) = (q.x - self.sent_from.x, q.y - self.sent_from.y);
        let ahead = (q.x - here.x) * ax + (q.y - here.y) * ay;
        let stopped = STOPPED.min(0.25 * self.speed.unwrap_or(self.g.max_speed));
        !onto || ahead <= 0.0 || speed < stopped
    }

    /// [`MavlinkVehicle::reached`] by what it last reported (where it was last, if nothing).
    fn reached_now(&self, q: Point, onto: bool) -> bool {
        let speed = self.ap.telemetry().position.map_or(0.0, |p| p.speed);
        self.reached(self.reported().unwrap_or(self.at), speed, q, onto)
    }

    /// Waits until it reports itself at `q` ([`MavlinkVehicle::reached`]), watching that the
    /// autopilot stays in charge; a vehicle that does not get there within twice the time the
    /// fastest allowed speed takes (and 20 s of wall time) is an error.
    async fn arrive(&mut self, q: Point, onto: bool) -> Result<(), String> {
        let from = self.reported().unwrap_or(self.at);
        let mission_s = 2.0 * from.dist(q) / self.g.max_speed.max(0.05);
        let limit = Duration::from_secs_f64(mission_s / self.rate()) + Duration::from_secs(20);
        let began = tokio::time::Instant::now();
        loop {
            self.in_charge()?;
            if let Some(here) = self.reported() {
                self.at = here;
                if self.reached_now(q, onto) {
                    return Ok(());
                }
            }
            if began.elapsed() >= limit {
                return Err(format!(
                    "the vehicle did not get within {} m of ({:.2}, {:.2}) in {:.0} s of wall time (it is at ({:.2}, {:.2}))",
                    self.g.radius,
                    q.x,
                    q.y,
                    limit.as_secs_f64(),
                    self.at.x,
                    self.at.y
                ));
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }

    /// A ground vehicle that waits at a point (for its UAV, for the plan's time) has stopped
    /// before it says it is there: it reaches the acceptance radius still rolling, and its UAV
    /// lands where its state says it stands. Waits up to [`STOPPING`] of wall time for a
    /// reported ground speed below [`STOPPED`] (a rover that creeps on is said, not an error).
    async fn stop_here(&mut self) {
        let stopped = |t: &super::Telemetry| t.position.is_some_and(|p| p.speed < STOPPED);
        if let Err(e) = self.ap.wait_until("stopped", STOPPING, stopped).await {
            let speed = self.ap.telemetry().position.map(|p| p.speed);
            tracing::warn!(error = %e, speed, "the vehicle has not stopped at the point it waits at");
        }
        if let Some(here) = self.reported() {
            self.at = here;
        }
    }

    /// At `p`: gets there (when it moves by itself), then does what `p.mode` says from there.
    async fn reach_point(&mut self, p: TrackPoint) -> Result<f64, String> {
        let q = p.pos();
        let onto = self.onto.take() == Some(q);
        let moves = !self.copter() || self.flying || self.taking_off;
        if moves && self.taking_off {
            self.take_off().await?;
        }
        if moves && !self.reached_now(q, onto) {
            if self.target != Some(q) {
                self.send_to(&p, None).await?;
            }
            self.arrive(q, onto).await?;
        }
        if !self.copter() && p.mode == Mode::Wait {
            self.stop_here().await;
        }
        if p.mode == Mode::Docked {
            // Docked from here on: down first.
            self.begin_mode(p.mode).await?;
        }
        let ready = self.now().max(p.t);
        // On the UGV's pad too: it is where its UGV carried it.
        let here = self.reported().unwrap_or(q);
        self.at = here;
        self.executed.push(TrackPoint {
            t: ready,
            x: here.x,
            y: here.y,
            mode: p.mode,
        });
        if p.mode != Mode::Docked {
            self.begin_mode(p.mode).await?;
        }
        Ok(ready)
    }

    /// What the vehicle does from a point on: take off, land, stand docked, or fly/drive on.
    async fn begin_mode(&mut self, mode: Mode) -> Result<(), String> {
        match mode {
            Mode::Takeoff if self.copter() && !self.flying && !self.taking_off => {
                self.start_takeoff().await?;
            }
            Mode::Landing if self.copter() && (self.flying || self.taking_off) => {
                self.in_charge()?;
                self.ap.start_landing().await.map_err(explain)?;
                self.flying = false;
                self.taking_off = false;
                self.target = None;
            }
            Mode::Docked if self.copter() => {
                if self.flying {
                    self.ap.start_landing().await.map_err(explain)?;
                    self.flying = false;
                    self.target = None;
                }
                let wait = Duration::from_secs(60);
                self.ap
                    .wait_until("on the ground", wait, |t| {
                        // The landed state (asked for at 10 Hz), or, from an autopilot that
                        // does not send it, the height above home, still.
                        t.landed == Landed::OnGround
                            || (t.landed == Landed::Unknown
                                && t.position
                                    .is_some_and(|p| p.rel_alt < ON_PAD && p.speed < 0.2))
                    })
                    .await
                    .map_err(explain)?;
                // ArduPilot disarms as a landing ends; PX4 only 2 s after touchdown
                // (COM_DISARM_LAND), and a battery swap or a charge on the pad needs the
                // motors off before the next take-off, which may be due sooner: the agent
                // disarms a PX4 copter itself (accepted means disarmed). Before, a PX4 copter
                // taking off 0.2 s after a landing did so on the last sortie's pack.
                if self.ap.firmware() == Firmware::Px4 {
                    self.ap.disarm_on_ground().await.map_err(explain)?;
                }
                self.armed = false;
            }
            Mode::Fly | Mode::Cover | Mode::Hover if self.copter() && !self.flying => {
                // A sortie without a take-off point: take off here.
                self.take_off().await?;
            }
            _ => {}
        }
        Ok(())
    }
}

/// A refusal or a timeout as the operator reads it.
fn explain(e: VehicleError) -> String {
    e.to_string()
}

impl VehicleBackend for MavlinkVehicle {
    fn begin(&mut self, launch: Point, clock: Arc<dyn Clock>) {
        self.launch = launch;
        self.clock = Some(clock);
        self.at = self.reported().unwrap_or(launch);
        if launch.dist(self.at) > 10.0 * self.g.radius.max(1.0) {
            tracing::warn!(
                x = self.at.x,
                y = self.at.y,
                launch_x = launch.x,
                launch_y = launch.y,
                "the vehicle reports itself far from the mission's launch point: is --origin its latitude and longitude?"
            );
        }
    }

    fn head_for(
        &mut self,
        p: TrackPoint,
        speed: Option<f64>,
        approach: Approach,
    ) -> Pending<'_, ()> {
        self.onto = (approach == Approach::Onto).then_some(p.pos());
        Box::pin(async move {
            if self.copter() && self.taking_off {
                // A target sent during the climb may be refused: the climb ends first.
                self.take_off().await?;
            }
            if self.copter() && !self.flying {
                if p.mode == Mode::Takeoff && !self.armed {
                    // Armed (and in its guided mode) just before the take-off is due: the
                    // heartbeat that shows it comes once a second. Before, it armed as the
                    // charge began, and the pad charged nothing from there on.
                    if let Some(clock) = self.clock.clone() {
                        let lead = ARM_LEAD.as_secs_f64() * self.rate();
                        clock.sleep_until(p.t - lead).await;
                    }
                    self.arm().await?;
                }
                return Ok(());
            }
            if self.target != Some(p.pos()) {
                self.send_to(&p, speed).await?;
            }
            Ok(())
        })
    }

    fn reach(&mut self, p: TrackPoint) -> Pending<'_, f64> {
        Box::pin(self.reach_point(p))
    }

    fn position(&self) -> Point {
        self.reported().unwrap_or(self.at)
    }

    fn reported_position(&self) -> Option<Point> {
        self.reported()
    }

    fn reported_battery(&self) -> Option<(f64, f64)> {
        let t = self.ap.telemetry();
        let (f, at) = t.battery.zip(t.battery_at)?;
        // The part of the pack above the autopilot's own failsafe: what the model's battery is.
        let floor = self.g.battery_floor.clamp(0.0, 0.99);
        let usable = ((f - floor) / (1.0 - floor)).max(0.0);
        Some((
            usable,
            self.now() - at.elapsed().as_secs_f64() * self.rate(),
        ))
    }

    fn take_executed(&mut self) -> Vec<TrackPoint> {
        std::mem::take(&mut self.executed)
    }

    fn taken_over(&self) -> Option<Takeover> {
        if self.ap.silent_for() >= SILENT {
            return Some(Takeover::Silent);
        }
        let mode = self.ap.taken_over()?;
        Some(match mode.map(|m| m.behaviour) {
            Ok(Behaviour::Rtl) => Takeover::Rtl,
            Ok(Behaviour::Land) => Takeover::Land,
            _ => Takeover::Pilot,
        })
    }

    fn reported_airborne(&self) -> Option<bool> {
        let t = self.ap.telemetry();
        Some(match t.landed {
            Landed::InAir | Landed::TakingOff | Landed::Landing => true,
            Landed::OnGround => false,
            Landed::Unknown => t.position.is_some_and(|p| p.rel_alt > ON_PAD),
        })
    }

    fn take_back(&mut self) -> bool {
        let t = self.ap.telemetry();
        self.target = None;
        self.speed = None;
        self.taking_off = false;
        self.armed = t.heartbeat.is_some_and(|h| h.armed);
        self.flying = self.reported_airborne().unwrap_or(self.flying);
        if let Some(here) = self.reported() {
            self.at = here;
        }
        !self.copter() || self.flying
    }
}
