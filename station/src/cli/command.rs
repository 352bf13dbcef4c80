//! `command`: the operator's commands to the vehicles of a running mission.

use super::{emit, runtime};
use agcvg_agent::CommonArgs;
use agcvg_shared::Order;
use agcvg_station::command::{fresh_id, rosters, send, Ack, ANSWER_WITHIN};
use anyhow::{bail, Result};
use std::time::Duration;

/// Command the vehicles of a running mission: hold, resume, abort the sortie, end the mission.
///
/// Sends the order to every vehicle of the mission (or those given with --vehicle) as the
/// ground station, and prints each vehicle's answer: accepted (and what it does) or refused
/// (and why). In a secure fleet only the ground station's certificate may command vehicles:
/// give its `operator.json5` (from `fleet init`; `sim` names its own in its log).
///
///   hold     stop at the next track point and stay (a UAV in the air hovers; its failsafe
///            still leaves the hold for the UGV when the battery needs it)
///   resume   go on after a hold, late by the hold
///   abort    the UAV leaves its sortie and flies straight to its rendezvous to land on the
///            UGV; the ground station plans the rest of the mission from there
///   end      a UAV in the air lands on the UGV at its rendezvous, a UAV on board stays
///            there; both stand and the mission's record is closed
///
/// Every accepted command is in the vehicle's next state, its journal and the execution
/// record. Exits 0 when every vehicle asked accepted, 1 otherwise.
#[derive(clap::Args)]
#[command(verbatim_doc_comment)]
pub struct CommandArgs {
    /// What to do.
    #[arg(value_parser = parse_order)]
    order: Order,
    #[command(flatten)]
    zenoh: CommonArgs,
    /// Fleet id.
    #[arg(long)]
    fleet: String,
    /// Mission id (the planner service's; by default the fleet's only mission).
    #[arg(long)]
    mission: Option<String>,
    /// Only this vehicle (repeat for more); by default every vehicle of the mission.
    #[arg(long = "vehicle")]
    vehicles: Vec<String>,
    /// Seconds each vehicle is given to answer.
    #[arg(long, default_value_t = ANSWER_WITHIN.as_secs_f64())]
    timeout: f64,
    /// Print the answers as JSON.
    #[arg(long)]
    json: bool,
}

fn parse_order(s: &str) -> Result<Order, String> {
    s.parse()
}

impl CommandArgs {
    pub fn run(self) -> Result<()> {
        if self.zenoh.connect.is_empty() && self.zenoh.config.is_none() {
            bail!("give the ground station's operator file with --config (fleet init's ground-station/operator.json5), or the router's endpoint with --connect");
        }
        if !(self.timeout.is_finite() && self.timeout > 0.0 && self.timeout <= 600.0) {
            bail!(
                "--timeout must be a number of seconds in (0, 600], got {}",
                self.timeout
            );
        }
        for v in self.vehicles.iter().chain(&self.mission) {
            agcvg_shared::keys::check_id(v).map_err(anyhow::Error::msg)?;
        }
        let zconfig = self
            .zenoh
            .zenoh_config("client")
            .map_err(anyhow::Error::msg)?;
        runtime()?.block_on(async move {
            let session = tokio::time::timeout(Duration::from_secs(10), zenoh::open(zconfig))
                .await
                .map_err(|_| anyhow::anyhow!("no router answered within 10 s"))?
                .map_err(|e| {
                    anyhow::anyhow!(
                        "cannot connect: {}",
                        agcvg_agent::without_source_paths(&e.to_string())
                    )
                })?;
            let r = self.command(&session).await;
            let _ = session.close().await;
            r
        })
    }

    async fn command(&self, session: &zenoh::Session) -> Result<()> {
        let within = Duration::from_secs_f64(self.timeout);
        let (mission, vehicles) = self.addressed(session, within).await?;
        let id = fresh_id();
        let acks = send(
            session,
            &self.fleet,
            &mission,
            &vehicles,
            self.order,
            id,
            within,
        )
        .await;
        if self.json {
            let doc = serde_json::json!({
                "mission": mission,
                "order": self.order,
                "id": id,
                "acks": acks,
            });
            emit(&(serde_json::to_string_pretty(&doc)? + "\n"))?;
        } else {
            let mut text = format!("{} to mission {mission} (command {id}):\n", self.order);
            for a in &acks {
                text.push_str(&format!("  {}\n", a.line()));
            }
            emit(&text)?;
        }
        let missing: Vec<&Ack> = acks.iter().filter(|a| !a.accepted()).collect();
        if !missing.is_empty() {
            let who: Vec<&str> = missing.iter().map(|a| a.vehicle.as_str()).collect();
            bail!("not accepted by {}", who.join(", "));
        }
        Ok(())
    }

    /// The mission and the vehicles to command: as given, or from the service's rosters.
    async fn addressed(
        &self,
        session: &zenoh::Session,
        within: Duration,
    ) -> Result<(String, Vec<String>)> {
        if let (Some(m), false) = (&self.mission, self.vehicles.is_empty()) {
            return Ok((m.clone(), self.vehicles.clone()));
        }
        let all = rosters(session, &self.fleet, within)
            .await
            .map_err(anyhow::Error::msg)?;
        let mission = match (&self.mission, all.len()) {
            (Some(m), _) => m.clone(),
            (None, 1) => all.keys().next().expect("one").clone(),
            (None, 0) => bail!(
                "fleet `{}`: no planner service answers with its missions (is the fleet id right, and the service up?); give --mission and --vehicle to command vehicles without it",
                self.fleet
            ),
            (None, _) => bail!(
                "fleet `{}` runs {} missions ({}): say which with --mission",
                self.fleet,
                all.len(),
                all.keys().cloned().collect::<Vec<_>>().join(", ")
            ),
        };
        if !self.vehicles.is_empty() {
            return Ok((mission, self.vehicles.clone()));
        }
        match all.get(&mission) {
            Some(v) => Ok((mission, v.clone())),
            None => bail!(
                "fleet `{}` has no mission `{mission}` (its missions: {}); give --vehicle to command vehicles without the service",
                self.fleet,
                all.keys().cloned().collect::<Vec<_>>().join(", ")
            ),
        }
    }
}
