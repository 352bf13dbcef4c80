//! The page's commands: `POST /api/missions/{id}/command` with `{"order": "hold"}` (and
//! optionally `"vehicles": [...]`) sends the order to the mission's vehicles through the
//! service's own zenoh session (the ground station) and answers with every vehicle's answer,
//! which also goes to every page as a `command` event. Only JSON bodies are taken: a form or a
//! page of another origin cannot post one without the browser's preflight, which this server
//! does not grant.

use super::feed::{CommandSent, Feed};
use crate::command::{fresh_id, send, ANSWER_WITHIN};
use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use axum::routing::post;
use axum::{Json, Router};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::sync::Arc;

/// What the page commands the vehicles with: the service's session, the fleet, and each
/// mission's vehicles.
#[derive(Clone)]
pub struct Commander {
    session: zenoh::Session,
    fleet: String,
    rosters: BTreeMap<String, Vec<String>>,
}

impl Commander {
    /// Commands through `session` to the vehicles of `missions` in `fleet`.
    pub fn new(
        session: &zenoh::Session,
        fleet: &str,
        missions: &[crate::service::Mission],
    ) -> Self {
        Commander {
            session: session.clone(),
            fleet: fleet.to_string(),
            rosters: missions
                .iter()
                .map(|m| {
                    let ids = m.plan.vehicles.iter().map(|v| v.id.clone()).collect();
                    (m.id.clone(), ids)
                })
                .collect(),
        }
    }
}

/// A command as the page posts it.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Posted {
    order: agcvg_shared::Order,
    /// Only these vehicles of the mission (all of them when empty).
    #[serde(default)]
    vehicles: Vec<String>,
}

#[derive(Clone)]
struct Commands {
    feed: Arc<Feed>,
    commander: Option<Commander>,
}

/// The command route.
pub(super) fn routes(feed: Arc<Feed>, commander: Option<Commander>) -> Router {
    Router::new()
        .route("/api/missions/{id}/command", post(command))
        .with_state(Commands { feed, commander })
}

async fn command(
    State(c): State<Commands>,
    Path(id): Path<String>,
    body: Result<Json<Posted>, axum::extract::rejection::JsonRejection>,
) -> Response {
    let Some(commander) = &c.commander else {
        return super::error(
            StatusCode::FORBIDDEN,
            "commands are off on this page (it listens beyond this machine, or has no fleet to command): use `agcvg-planner command` with the operator's certificate".into(),
        );
    };
    let Some(roster) = commander.rosters.get(&id) else {
        return super::error(StatusCode::NOT_FOUND, format!("no mission `{id}`"));
    };
    let posted = match body {
        Ok(Json(p)) => p,
        Err(e) => {
            return super::error(
                e.status(),
                format!("a command is a JSON object {{\"order\": \"hold\" | \"resume\" | \"abort\" | \"end\", \"vehicles\": [...]}}: {}", e.body_text()),
            )
        }
    };
    if let Some(v) = posted.vehicles.iter().find(|v| !roster.contains(v)) {
        return super::error(
            StatusCode::NOT_FOUND,
            format!(
                "mission `{id}` has no vehicle `{v}` (its vehicles: {})",
                roster.join(", ")
            ),
        );
    }
    let vehicles = match posted.vehicles.is_empty() {
        true => roster.clone(),
        false => posted.vehicles,
    };
    let cid = fresh_id();
    tracing::warn!(mission = %id, order = %posted.order, id = cid, vehicles = %vehicles.join(","), "operator's command from the web view");
    let acks = send(
        &commander.session,
        &commander.fleet,
        &id,
        &vehicles,
        posted.order,
        cid,
        ANSWER_WITHIN,
    )
    .await;
    for a in &acks {
        tracing::warn!(mission = %id, "{}", a.line());
    }
    let sent = CommandSent {
        mission: id,
        order: posted.order,
        id: cid,
        acks,
    };
    c.feed.commanded(sent.clone());
    Json(sent).into_response()
}
