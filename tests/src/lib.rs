//! The in-process multi-agent harness: the planner service and one agent per vehicle as tasks in
//! one process, each with its own zenoh session (the service a router on `tcp/127.0.0.1:0` with
//! multicast scouting off, the agents clients connected to the locator it reports), running a
//! scenario to the end and returning what each vehicle did.
#![deny(missing_docs)]

pub mod autopilots;

use agcvg_agent::{
    run_agent, zenoh_config, AgentConfig, AgentReport, ClockSpec, Endpoints, SimulatedVehicle,
    VehicleBackend,
};
use agcvg_planner::{plan_checked, Method, PlanOptions, World};
use agcvg_shared::{Plan, Point, Tolerance};
use agcvg_station::{serve, Mission, ServeConfig, ServeOutcome};
use anyhow::{anyhow, Context, Result};
use std::path::Path;
use std::time::Duration;
use tokio::task::JoinHandle;
use zenoh::Session;

/// Longest any step of a harness run may take before the test fails instead of hanging.
pub const STEP: Duration = Duration::from_secs(60);

/// Awaits `f` for at most [`STEP`].
pub async fn within<T>(what: &str, f: impl std::future::Future<Output = T>) -> Result<T> {
    tokio::time::timeout(STEP, f)
        .await
        .map_err(|_| anyhow!("timed out: {what}"))
}

fn endpoints(mode: &str, connect: Vec<String>, listen: Vec<String>) -> Endpoints {
    Endpoints {
        mode: mode.into(),
        connect,
        listen,
    }
}

/// A router session listening on a free loopback port, and the locator it listens on.
pub async fn router() -> Result<(Session, String)> {
    let cfg = zenoh_config(
        &endpoints("router", vec![], vec!["tcp/127.0.0.1:0".into()]),
        None,
    )
    .map_err(anyhow::Error::msg)?;
    let s = within("router session", async { zenoh::open(cfg).await })
        .await?
        .map_err(|e| anyhow!("{e}"))?;
    let loc = within("locators", async { s.info().locators().await })
        .await?
        .into_iter()
        .map(|l| l.to_string())
        .find(|l| l.starts_with("tcp/127.0.0.1:"))
        .context("router has no loopback locator")?;
    Ok((s, loc))
}

/// A client session connected to `locator`.
pub async fn client(locator: &str) -> Result<Session> {
    let cfg = zenoh_config(&endpoints("client", vec![locator.into()], vec![]), None)
        .map_err(anyhow::Error::msg)?;
    within("client session", async { zenoh::open(cfg).await })
        .await?
        .map_err(|e| anyhow!("{e}"))
}

/// A running planner service.
pub struct Service {
    /// The router session it serves on.
    pub session: Session,
    /// Where agents connect.
    pub locator: String,
    /// The plan it serves.
    pub plan: Plan,
    task: JoinHandle<Result<ServeOutcome>>,
    stop: tokio::sync::watch::Sender<bool>,
}

impl Service {
    /// Plans `scenario` with `method` and serves it to `fleet`.
    pub async fn start(scenario: &Path, method: Method, fleet: &str) -> Result<Service> {
        Service::start_world(World::load(scenario)?, method, fleet).await
    }

    /// Plans `world` (a scenario as loaded, perhaps changed by the test) and serves it.
    pub async fn start_world(world: World, method: Method, fleet: &str) -> Result<Service> {
        Service::start_recording(world, method, fleet, None).await
    }

    /// [`Service::start_world`], its record carrying `tolerance` (vehicles that report where
    /// they are: the MAVLink backend).
    pub async fn start_recording(
        world: World,
        method: Method,
        fleet: &str,
        tolerance: Option<Tolerance>,
    ) -> Result<Service> {
        // Planning is synchronous: off the async runtime.
        let (world, plan) = tokio::task::spawn_blocking(move || -> Result<(World, Plan)> {
            let plan = plan_checked(&world, method, &PlanOptions::default())?;
            Ok((world, plan))
        })
        .await??;
        let (session, locator) = router().await?;
        let (stop, rx) = tokio::sync::watch::channel(false);
        let cfg = ServeConfig {
            fleet: fleet.into(),
            exit_when_done: true,
            progress: None,
            feed: None,
            signer: None,
            durable: None,
        };
        let mission = Mission {
            id: world.file.name.clone(),
            world,
            plan: plan.clone(),
            record: None,
            epoch: agcvg_station::service::new_epoch(),
            tolerance,
        };
        let s2 = session.clone();
        let task = tokio::spawn(async move {
            serve(&s2, &[mission], cfg, rx)
                .await
                .map_err(anyhow::Error::from)
        });
        Ok(Service {
            session,
            locator,
            plan,
            task,
            stop,
        })
    }

    /// Waits for the mission to complete and returns the execution.
    pub async fn finish(self) -> Result<Plan> {
        self.finish_within(STEP).await
    }

    /// Waits at most `limit` for the mission to complete and returns the execution.
    pub async fn finish_within(self, limit: Duration) -> Result<Plan> {
        let out = tokio::time::timeout(limit, self.task)
            .await
            .map_err(|_| anyhow!("timed out: mission completion, after {limit:?}"))???;
        let _ = self.stop.send(true);
        let _ = self.session.close().await;
        out.execution()
            .cloned()
            .context("service stopped before the mission completed")
    }
}

/// A running agent.
pub struct Agent {
    /// Its session.
    pub session: Session,
    task: JoinHandle<Result<AgentReport>>,
}

impl Agent {
    /// Starts the agent of `vehicle` on its own client session.
    pub async fn start(
        locator: &str,
        fleet: &str,
        vehicle: &str,
        clock: ClockSpec,
    ) -> Result<Agent> {
        Agent::start_with(
            locator,
            fleet,
            vehicle,
            clock,
            SimulatedVehicle::at(Point::default()),
        )
        .await
    }

    /// Starts the agent of `vehicle` driving `vehicle_backend` (a simulated vehicle with faults).
    pub async fn start_with(
        locator: &str,
        fleet: &str,
        vehicle: &str,
        clock: ClockSpec,
        vehicle_backend: SimulatedVehicle,
    ) -> Result<Agent> {
        Agent::start_on(locator, fleet, vehicle, clock, Box::new(vehicle_backend)).await
    }

    /// Starts the agent of `vehicle` driving `backend` (any: an autopilot over MAVLink,
    /// [`autopilots::backend`]).
    pub async fn start_on(
        locator: &str,
        fleet: &str,
        vehicle: &str,
        clock: ClockSpec,
        backend: Box<dyn VehicleBackend>,
    ) -> Result<Agent> {
        let session = client(locator).await?;
        let cfg = AgentConfig {
            fleet: fleet.into(),
            vehicle: vehicle.into(),
            patience: Some(STEP),
            takeover: agcvg_agent::TAKEOVER,
            failsafe_reserve: agcvg_agent::FAILSAFE_RESERVE,
            link_loss_timeout: agcvg_agent::LINK_LOSS_TIMEOUT,
            lease: agcvg_agent::LEASE,
            mission_key: None,
            journal: None,
        };
        let s2 = session.clone();
        let task = tokio::spawn(async move {
            run_agent(&s2, cfg, clock, backend, std::future::pending())
                .await
                .map_err(anyhow::Error::from)
        });
        Ok(Agent { session, task })
    }

    /// Waits for the agent's mission to end.
    pub async fn finish(self) -> Result<AgentReport> {
        self.finish_within(STEP).await
    }

    /// Waits at most `limit` for the agent's mission to end (a mission on a wall clock takes
    /// its time).
    pub async fn finish_within(self, limit: Duration) -> Result<AgentReport> {
        let r = tokio::time::timeout(limit, self.task)
            .await
            .map_err(|_| anyhow!("timed out: agent, after {limit:?}"))???;
        let _ = self.session.close().await;
        Ok(r)
    }

    /// Kills the agent as a crash would: its task stops where it is and its session goes away.
    pub async fn kill(self) {
        self.task.abort();
        let _ = self.task.await;
        let _ = self.session.close().await;
    }
}

/// What a harness run produced.
pub struct Run {
    /// The plan served.
    pub plan: Plan,
    /// The execution as recorded by the service.
    pub execution: Plan,
    /// Each agent's report.
    pub reports: Vec<AgentReport>,
}

/// Runs `scenario` with one agent per vehicle in virtual time, to the end.
pub async fn run_scenario(scenario: &Path, method: Method, fleet: &str) -> Result<Run> {
    let service = Service::start(scenario, method, fleet).await?;
    let ids: Vec<String> = service.plan.vehicles.iter().map(|v| v.id.clone()).collect();
    let mut agents = Vec::new();
    for id in &ids {
        agents.push(Agent::start(&service.locator, fleet, id, ClockSpec::Virtual).await?);
    }
    let mut reports = Vec::new();
    for a in agents {
        reports.push(a.finish().await?);
    }
    let plan = service.plan.clone();
    let execution = service.finish().await?;
    Ok(Run {
        plan,
        execution,
        reports,
    })
}
