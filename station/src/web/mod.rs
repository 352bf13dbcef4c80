//! The ground station's live view in the browser (`serve --http ADDR`, `sim --http ADDR`): one
//! page with its assets embedded (no build step, no internet), a JSON API over the same data,
//! and a server-sent event stream. It reads only the [`Feed`] the service writes; docs/web.md
//! documents the API.

mod feed;
mod schemas;

mod commands;

pub use commands::Commander;
pub use feed::{
    ApiError, ApiEvent, CommandSent, Feed, MissionEnd, MissionView, NextRendezvous, VehicleView,
    LATE_S,
};
pub use schemas::api_schemas;

use axum::extract::{Path, State};
use axum::http::{header, StatusCode};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::{Json, Router};
use std::convert::Infallible;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::broadcast::error::RecvError;

/// The page: HTML, CSS and JavaScript in one file, compiled into the binary.
const PAGE: &str = include_str!("page.html");

/// Why the web view cannot start.
#[derive(Debug, thiserror::Error)]
#[error("--http {addr}: cannot listen: {source}")]
pub struct WebError {
    /// The address asked for.
    pub addr: String,
    /// The OS error.
    pub source: std::io::Error,
}

/// Listens on `addr` and serves the view of `feed` in a task until the runtime ends, with the
/// operator's commands through `commander` when the address is a loopback one (the page is
/// then the operator's own; on any other address the commands are off, said once). Returns
/// the address it listens on (the real port when `addr` asks for port 0).
pub async fn start(
    addr: &str,
    feed: Arc<Feed>,
    commander: Option<Commander>,
) -> Result<(SocketAddr, tokio::task::JoinHandle<()>), WebError> {
    let err = |source| WebError {
        addr: addr.to_string(),
        source,
    };
    let listener = tokio::net::TcpListener::bind(addr).await.map_err(err)?;
    let local = listener.local_addr().map_err(err)?;
    let commander = match commander {
        Some(_) if !local.ip().is_loopback() => {
            tracing::warn!(addr = %local, "the web view listens beyond this machine: its command buttons are off (anyone reaching the page could command the vehicles); use `agcvg-planner command` with the operator's certificate, or listen on 127.0.0.1");
            None
        }
        c => c,
    };
    let app = router(feed, commander);
    let task = tokio::spawn(async move {
        if let Err(e) = axum::serve(listener, app).await {
            tracing::error!(error = %e, "web view stopped");
        }
    });
    tracing::info!(url = %format!("http://{local}/"), "web view up");
    Ok((local, task))
}

/// The routes.
pub fn router(feed: Arc<Feed>, commander: Option<Commander>) -> Router {
    let commands = commands::routes(feed.clone(), commander);
    Router::new()
        .route("/", get(page))
        .route("/api/missions", get(missions))
        .route("/api/missions/{id}/map.svg", get(map))
        .route("/api/vehicles", get(vehicles))
        .route("/api/vehicles/{id}", get(vehicle))
        .route("/api/events", get(events))
        .fallback(not_found)
        .with_state(feed)
        .merge(commands)
}

async fn page() -> impl IntoResponse {
    (
        [
            (header::CONTENT_TYPE, "text/html; charset=utf-8"),
            (header::CACHE_CONTROL, "no-cache"),
        ],
        PAGE,
    )
}

async fn missions(State(feed): State<Arc<Feed>>) -> Json<Vec<MissionView>> {
    Json(feed.missions())
}

async fn vehicles(State(feed): State<Arc<Feed>>) -> Json<Vec<VehicleView>> {
    Json(feed.vehicles())
}

pub(crate) fn error(status: StatusCode, message: String) -> Response {
    (status, Json(ApiError { error: message })).into_response()
}

async fn vehicle(State(feed): State<Arc<Feed>>, Path(id): Path<String>) -> Response {
    match feed.vehicle(&id) {
        Some(v) => Json(v).into_response(),
        None => error(StatusCode::NOT_FOUND, format!("no vehicle `{id}`")),
    }
}

async fn map(State(feed): State<Arc<Feed>>, Path(id): Path<String>) -> Response {
    match feed.map(&id) {
        Some(svg) => ([(header::CONTENT_TYPE, "image/svg+xml")], svg.to_string()).into_response(),
        None => error(StatusCode::NOT_FOUND, format!("no mission `{id}`")),
    }
}

async fn not_found(uri: axum::http::Uri) -> Response {
    error(
        StatusCode::NOT_FOUND,
        format!("no such page: {}", uri.path()),
    )
}

/// The live stream: a `vehicles` event with every vehicle first, then a `vehicle` event per
/// change and a `mission` event as a mission ends (its verdict); a client that fell behind gets
/// `vehicles` again.
async fn events(
    State(feed): State<Arc<Feed>>,
) -> Sse<impl futures_util::Stream<Item = Result<Event, Infallible>>> {
    let rx = feed.subscribe();
    let snapshot = |feed: &Feed| {
        let all = ApiEvent::Vehicles {
            vehicles: feed.vehicles(),
        };
        Event::default().event("vehicles").data(all.to_json())
    };
    let first = snapshot(&feed);
    let stream = futures_util::stream::unfold(
        (Some(first), rx, feed),
        move |(first, mut rx, feed)| async move {
            if let Some(e) = first {
                return Some((Ok(e), (None, rx, feed)));
            }
            loop {
                match rx.recv().await {
                    Ok((name, text)) => {
                        let e = Event::default().event(name).data(&*text);
                        return Some((Ok(e), (None, rx, feed)));
                    }
                    Err(RecvError::Lagged(_)) => {
                        let e = snapshot(&feed);
                        return Some((Ok(e), (None, rx, feed)));
                    }
                    Err(RecvError::Closed) => return None,
                }
            }
        },
    );
    Sse::new(stream).keep_alive(KeepAlive::new().interval(Duration::from_secs(5)))
}
