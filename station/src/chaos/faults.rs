//! What can go wrong in a run, drawn from the campaign's seed and the run's number alone (the
//! same campaign injects the same faults on every machine).

use agcvg_shared::{Plan, VehicleKind};
use serde::Serialize;

/// A kind of fault.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum FaultKind {
    /// The UAV's agent SIGKILLed, started again after a while.
    UavKilled,
    /// The UGV's agent SIGKILLed, started again after a while.
    UgvKilled,
    /// `serve` SIGKILLed, started again (same durable store) after a while.
    ServiceKilled,
    /// `serve` SIGKILLed for good: the team finishes alone, the journals are the record.
    ServiceLost,
    /// A link cut for a while (connections reset, new ones refused).
    LinkCut,
    /// A link black-holed for a while (connections open, nothing through).
    BlackHole,
    /// The UGV held up (`--stall`).
    UgvStall,
    /// The UAV cut off from everyone (its ground link and the team link cut at once) for a
    /// while: its link-loss action and onboard failsafes alone decide.
    UavIsolated,
    /// The UGV cut off from everyone for a while. Not in the default campaign: to its UAV and
    /// the ground station an isolated UGV looks like one whose agent died (every token gone at
    /// once), so a UAV short of battery flies to where the UGV last stood, while the UGV
    /// drives on to the rendezvous point; past the UAV's margin no protocol can bring them
    /// together (docs/runtime.md, "What no runtime can survive").
    UgvIsolated,
    /// The UAV's agent frozen (SIGSTOP) for a while, then let go on (SIGCONT): a hung onboard
    /// computer whose autopilot flies on; the agent says nothing meanwhile and its token stays.
    UavFrozen,
    /// The UGV's agent frozen for a while, then let go on.
    UgvFrozen,
    /// Both agents SIGKILLed together, started again together after a while: nobody onboard
    /// to ask the time, the mission clock alone says how long they were down.
    BothKilled,
    /// `serve` frozen (SIGSTOP) for a while, then let go on (SIGCONT): a hung ground station
    /// whose connections stay open.
    ServiceFrozen,
    /// `serve` SIGKILLed, its durable store cut to half its size, and `serve` started again
    /// on it after a while: the store is set aside, the mission planned again, and the
    /// journals rebuild the record.
    StoreDamaged,
    /// `serve`'s durable store on a small filesystem of its own (a tmpfs in a mount namespace
    /// of the run's own: needs root and util-linux), filled for a while, then emptied: the
    /// mission goes on in memory, its states held and written once there is room.
    DiskFull,
    /// MAVLink only: the UAV's autopilot link silent for a while (`silent@T:S`: a cable, a
    /// radio, a reboot): a take-over by silence, then the sortie left for the UGV.
    AutopilotSilent,
    /// MAVLink only: a pilot takes the UAV over for a while and hands it back (`pilot@T:S`).
    #[serde(rename = "pilot")]
    PilotTakeover,
    /// MAVLink only: the UAV's pack drains 1.05 to 1.25 times as fast as the model from a
    /// moment on (`drain@T:F`): the failsafe counts the autopilot's battery.
    WeakPack,
    /// MAVLink only: a gust of 2 to 6 m/s pushes the UAV off its track for a while
    /// (`gust@T:S:SPEED:TOWARD`).
    Gust,
}

impl FaultKind {
    /// Every kind, in the report's order: the default ones, then [`FaultKind::UgvIsolated`].
    pub const ALL: [FaultKind; 19] = [
        FaultKind::UavKilled,
        FaultKind::UgvKilled,
        FaultKind::ServiceKilled,
        FaultKind::ServiceLost,
        FaultKind::LinkCut,
        FaultKind::BlackHole,
        FaultKind::UgvStall,
        FaultKind::UavIsolated,
        FaultKind::UavFrozen,
        FaultKind::UgvFrozen,
        FaultKind::BothKilled,
        FaultKind::ServiceFrozen,
        FaultKind::StoreDamaged,
        FaultKind::DiskFull,
        FaultKind::UgvIsolated,
        FaultKind::AutopilotSilent,
        FaultKind::PilotTakeover,
        FaultKind::WeakPack,
        FaultKind::Gust,
    ];

    /// The kinds a campaign draws from unless told (`--fault`): every kind of the runtime but
    /// [`FaultKind::UgvIsolated`].
    pub const DEFAULT: &'static [FaultKind] = FaultKind::ALL.split_at(14).0;

    /// The simulated autopilot's own faults (`--vehicles mavlink` only).
    pub const AUTOPILOT: &'static [FaultKind] = FaultKind::ALL.split_at(15).1;

    /// Whether it is a fault of the simulated autopilot (`--vehicles mavlink` only).
    pub fn of_autopilot(self) -> bool {
        FaultKind::AUTOPILOT.contains(&self)
    }

    /// The vehicle whose agent a kill or a freeze strikes.
    pub fn agent(self) -> Option<VehicleKind> {
        match self {
            FaultKind::UavKilled | FaultKind::UavFrozen => Some(VehicleKind::Uav),
            FaultKind::UgvKilled | FaultKind::UgvFrozen => Some(VehicleKind::Ugv),
            _ => None,
        }
    }

    /// Whether it cuts one vehicle off from everyone.
    pub fn isolates(self) -> bool {
        matches!(self, FaultKind::UavIsolated | FaultKind::UgvIsolated)
    }

    /// Whether it freezes an agent.
    pub fn freezes(self) -> bool {
        matches!(self, FaultKind::UavFrozen | FaultKind::UgvFrozen)
    }

    /// Its name on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            FaultKind::UavKilled => "uav-killed",
            FaultKind::UgvKilled => "ugv-killed",
            FaultKind::ServiceKilled => "service-killed",
            FaultKind::ServiceLost => "service-lost",
            FaultKind::LinkCut => "link-cut",
            FaultKind::BlackHole => "black-hole",
            FaultKind::UgvStall => "ugv-stall",
            FaultKind::UavIsolated => "uav-isolated",
            FaultKind::UgvIsolated => "ugv-isolated",
            FaultKind::UavFrozen => "uav-frozen",
            FaultKind::UgvFrozen => "ugv-frozen",
            FaultKind::BothKilled => "both-killed",
            FaultKind::ServiceFrozen => "service-frozen",
            FaultKind::StoreDamaged => "store-damaged",
            FaultKind::DiskFull => "disk-full",
            FaultKind::AutopilotSilent => "autopilot-silent",
            FaultKind::PilotTakeover => "pilot",
            FaultKind::WeakPack => "weak-pack",
            FaultKind::Gust => "gust",
        }
    }
}

impl std::fmt::Display for FaultKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for FaultKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        FaultKind::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| {
                let known: Vec<&str> = FaultKind::ALL.iter().map(|k| k.name()).collect();
                format!("unknown fault `{s}` (known: {})", known.join(", "))
            })
    }
}

/// A link of the team.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Link {
    /// The UAV's link to the ground station.
    UavGround,
    /// The UGV's link to the ground station.
    UgvGround,
    /// The team link (UAV to UGV).
    Team,
}

impl std::fmt::Display for Link {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Link::UavGround => "UAV-ground link",
            Link::UgvGround => "UGV-ground link",
            Link::Team => "team link",
        })
    }
}

/// One run's fault.
#[derive(Clone, Debug, Serialize)]
pub struct Fault {
    /// What.
    pub kind: FaultKind,
    /// When, mission time, s.
    pub at: f64,
    /// For kills: wall seconds until the process is started again (none: never); for links:
    /// wall seconds the link stays down.
    pub down: Option<f64>,
    /// For a stall: mission seconds the UGV is held up.
    pub stall: Option<f64>,
    /// For link faults: which link; for an isolated vehicle: its ground link (the team link
    /// goes down with it).
    pub link: Option<Link>,
    /// The run's clock rate (`scaled:K`).
    pub scale: f64,
    /// For an autopilot's fault: the UAV's simulator's `--fault` (its times in seconds since
    /// the simulator booted, a few seconds of wall time before the mission's start).
    pub autopilot: Option<String>,
}

impl std::fmt::Display for Fault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if let Some(spec) = &self.autopilot {
            return write!(
                f,
                "{} at {:.0} s (--fault {spec}) (scaled:{})",
                self.kind, self.at, self.scale
            );
        }
        write!(f, "{} at {:.0} s", self.kind, self.at)?;
        if let (false, Some(l)) = (self.kind.isolates(), self.link) {
            write!(f, " of the {l}")?;
        }
        match (self.kind, self.down, self.stall) {
            (_, _, Some(s)) => write!(f, " for {s:.0} s")?,
            (k, Some(d), _)
                if matches!(
                    k,
                    FaultKind::LinkCut
                        | FaultKind::BlackHole
                        | FaultKind::ServiceFrozen
                        | FaultKind::DiskFull
                ) || k.isolates()
                    || k.freezes() =>
            {
                write!(f, " for {d:.1} s wall ({:.0} s)", d * self.scale)?
            }
            (_, Some(d), _) => write!(
                f,
                ", started again {d:.2} s wall ({:.0} s) later",
                d * self.scale
            )?,
            (_, None, _) => write!(f, ", never started again")?,
        }
        write!(f, " (scaled:{})", self.scale)
    }
}

/// A small, fast generator (SplitMix64): enough to draw faults, the same on every platform.
#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    /// The generator of run `run` of the campaign seeded `seed`.
    pub fn new(seed: u64, run: usize) -> Rng {
        let mut r = Rng(seed ^ (run as u64).wrapping_mul(0xD1B5_4A32_D192_ED03));
        r.next_u64();
        r
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[lo, hi)`.
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        let u = (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        lo + (hi - lo) * u
    }

    /// One of `items`.
    pub fn pick<T: Copy>(&mut self, items: &[T]) -> T {
        items[(self.next_u64() % items.len() as u64) as usize]
    }
}

/// How long (wall seconds, to the hundredth) an outage lasts that the UAV may have to hover
/// through without news: its agent killed or frozen, the UAV cut off, the UGV's agent killed
/// or frozen (the UAV at the rendezvous point waits for it: a UGV killed as it arrived, before
/// its arrival got out, is not known to stand there). 5% to 50% of the battery reserve in mission
/// time: only the reserve can pay for the hover, and the record counts every second of it (a
/// longer outage is an honestly invalid record: the battery ran out).
fn hover_through(rng: &mut Rng, reserve: f64, scale: f64) -> f64 {
    let d = rng.uniform(0.05, 0.5) * reserve / scale;
    (d * 100.0).round() / 100.0
}

/// Wall seconds the runtime takes, beyond an outage itself, before a vehicle hears again: a
/// cut link's zenoh reconnection at its first retry (100 ms after the cut, see
/// [`reconnected_after`]) plus its handshake, or a killed agent's start (a process, a session,
/// its journal). A scaled clock multiplies it like any wall second, so the campaign keeps it
/// to half the reserve ([`clock_scale`]).
pub const RUNTIME_LAG: f64 = 0.15;

/// What a reconnection's handshake and the first states after it take, wall seconds.
const HANDSHAKE: f64 = 0.05;

/// The clock rate of a run: the planned makespan in about `wall` seconds, but never so fast
/// that [`RUNTIME_LAG`] costs more than half the battery reserve (the outages drawn take at
/// most the other half). At `scaled:4570`
/// (satellite in 20 s) the reserve of 450 s is 0.1 s of wall time, less than one zenoh
/// reconnection: every cut would empty the battery whatever the runtime did (chaos seed 60606,
/// `uav-isolated` at `scaled:4570`, battery -236 s).
pub fn clock_scale(makespan: f64, wall: f64, reserve: f64) -> f64 {
    let wanted = (makespan / wall).round().max(1.0);
    let cap = (0.5 * reserve / RUNTIME_LAG).floor().max(1.0);
    wanted.min(cap)
}

/// When, in wall seconds after a link was cut for `cut` seconds, zenoh's reconnection gets
/// through: its retries come at 0, then after [`agcvg_agent::RECONNECT_MS`]`.0` ms,
/// twice as long each time up to `.1` ms, and the first one after the cut ended succeeds;
/// [`HANDSHAKE`] more until states flow.
pub fn reconnected_after(cut: f64) -> f64 {
    let (init, max) = agcvg_agent::RECONNECT_MS;
    let (mut at, mut period) = (0.0, init as f64 / 1000.0);
    while at < cut {
        at += period;
        period = (period * 2.0).min(max as f64 / 1000.0);
    }
    at + HANDSHAKE
}

/// How long (wall seconds, to the hundredth) to cut a vehicle off so that it goes without news
/// for 5% to 50% of the battery reserve in mission time, reconnection included: the longest
/// cut whose [`reconnected_after`] fits the drawn outage (the shortest, 0.01 s, when none
/// does: the reconnection alone is the outage then, at most half the reserve by
/// [`clock_scale`]). The reconnection's back-off makes a cut of 0.3 s an outage of 0.75 s.
fn cut_through(rng: &mut Rng, reserve: f64, scale: f64) -> f64 {
    let outage = rng.uniform(0.05, 0.5) * reserve / scale;
    let mut cut: f64 = 0.01;
    while reconnected_after(cut + 0.01) <= outage && cut < outage {
        cut += 0.01;
    }
    (cut * 100.0).round() / 100.0
}

/// Rounded to a tenth (reports and logs read the same numbers the run used).
fn tenth(x: f64) -> f64 {
    (x * 10.0).round() / 10.0
}

impl Fault {
    /// Run `run`'s fault: its kind in turn from `kinds` (every kind gets its share), the rest
    /// drawn. Faults strike between 5% and 80% of the planned makespan. The UAV's agent stays
    /// down or frozen, the UAV is cut off, the UGV's agent is killed or frozen, or both agents
    /// are killed 5% to 50% of the battery reserve ([`hover_through`]); the service is killed
    /// (its store damaged or not) for 0.5 to 5 s, or frozen for 0.5 to 10 s; its disk is full
    /// for 0.5 to 6 s; links go
    /// down (or the UGV is isolated) for 0.5 to 6 s; the UGV stalls 2 to 30 s (mission time). The clock runs the mission in about `wall` seconds; `reserve` is the plan's
    /// battery reserve, s.
    pub fn draw(
        seed: u64,
        run: usize,
        kinds: &[FaultKind],
        plan: &Plan,
        reserve: f64,
        wall: f64,
        max_scale: f64,
    ) -> Fault {
        let mut rng = Rng::new(seed, run);
        let kind = kinds[run % kinds.len()];
        let makespan = plan.metrics.makespan;
        let scale = clock_scale(makespan, wall, reserve).min(max_scale.max(1.0));
        let at = tenth(rng.uniform(0.05, 0.8) * makespan);
        let mut f = Fault {
            kind,
            at,
            down: None,
            stall: None,
            link: None,
            scale,
            autopilot: None,
        };
        // An autopilot's outage in mission seconds, as long as the hovers above.
        let outage = |rng: &mut Rng| tenth(rng.uniform(0.05, 0.5) * reserve).max(1.0);
        match kind {
            FaultKind::UavKilled => f.down = Some(hover_through(&mut rng, reserve, scale)),
            FaultKind::UgvKilled => f.down = Some(hover_through(&mut rng, reserve, scale)),
            FaultKind::ServiceKilled => f.down = Some(tenth(rng.uniform(0.5, 5.0))),
            FaultKind::ServiceLost => {}
            FaultKind::LinkCut | FaultKind::BlackHole => {
                f.link = Some(rng.pick(&[Link::UavGround, Link::UgvGround, Link::Team]));
                f.down = Some(tenth(rng.uniform(0.5, 6.0)));
            }
            FaultKind::UgvStall => f.stall = Some(tenth(rng.uniform(2.0, 30.0))),
            FaultKind::UavIsolated => {
                f.link = Some(Link::UavGround);
                f.down = Some(cut_through(&mut rng, reserve, scale));
            }
            FaultKind::UgvIsolated => {
                f.link = Some(Link::UgvGround);
                f.down = Some(tenth(rng.uniform(0.5, 6.0)));
            }
            FaultKind::UavFrozen | FaultKind::UgvFrozen | FaultKind::BothKilled => {
                f.down = Some(hover_through(&mut rng, reserve, scale))
            }
            FaultKind::ServiceFrozen => f.down = Some(tenth(rng.uniform(0.5, 10.0))),
            FaultKind::StoreDamaged => f.down = Some(tenth(rng.uniform(0.5, 5.0))),
            FaultKind::DiskFull => f.down = Some(tenth(rng.uniform(0.5, 6.0))),
            FaultKind::AutopilotSilent => {
                f.autopilot = Some(format!("silent@{at}:{}", outage(&mut rng)))
            }
            FaultKind::PilotTakeover => {
                f.autopilot = Some(format!("pilot@{at}:{}", outage(&mut rng)))
            }
            FaultKind::WeakPack => {
                let factor = (rng.uniform(1.05, 1.25) * 100.0).round() / 100.0;
                f.autopilot = Some(format!("drain@{at}:{factor}"))
            }
            FaultKind::Gust => {
                let seconds = tenth(rng.uniform(2.0, 20.0));
                let speed = tenth(rng.uniform(2.0, 6.0));
                let toward = rng.uniform(0.0, 360.0).round();
                f.autopilot = Some(format!("gust@{at}:{seconds}:{speed}:{toward}"))
            }
        }
        f
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fast_clock_is_capped_where_the_runtimes_own_lag_would_eat_the_reserve() {
        // satellite in 20 s: scaled:4570 wanted, the reserve (450 s) is 0.1 s of wall time.
        assert_eq!(clock_scale(91_400.0, 20.0, 450.0), 1500.0);
        assert!(RUNTIME_LAG * clock_scale(91_400.0, 20.0, 450.0) <= 0.5 * 450.0);
        // a small mission keeps the rate that makes it last `wall` seconds.
        assert_eq!(clock_scale(1_240.0, 20.0, 75.0), 62.0);
        assert_eq!(clock_scale(617.0, 20.0, 12.0), 31.0);
        assert_eq!(clock_scale(5.0, 20.0, 75.0), 1.0);
    }

    #[test]
    fn reconnection_follows_the_agents_back_off() {
        let hs = HANDSHAKE;
        assert!((reconnected_after(0.02) - (0.1 + hs)).abs() < 1e-9);
        assert!((reconnected_after(0.25) - (0.3 + hs)).abs() < 1e-9);
        assert!((reconnected_after(0.5) - (0.7 + hs)).abs() < 1e-9);
        // 0.1, 0.3, 0.7, then every 0.5 s.
        assert!((reconnected_after(1.0) - (1.2 + hs)).abs() < 1e-9);
        assert!((reconnected_after(2.0) - (2.2 + hs)).abs() < 1e-9);
    }

    #[test]
    fn a_cut_with_its_reconnection_stays_within_half_the_reserve() {
        for (makespan, reserve) in [(91_400.0, 450.0), (1_240.0, 75.0), (20_000.0, 300.0)] {
            let scale = clock_scale(makespan, 20.0, reserve);
            for run in 0..200 {
                let mut rng = Rng::new(60606, run);
                let cut = cut_through(&mut rng, reserve, scale);
                assert!(cut >= 0.01, "{cut}");
                let outage = reconnected_after(cut) * scale;
                assert!(
                    outage <= 0.5 * reserve + 1e-6,
                    "run {run}: a cut of {cut} s is {outage} s of mission time, reserve {reserve}"
                );
            }
        }
    }
}
