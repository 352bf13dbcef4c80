//! The MAVLink link to an autopilot: rust-mavlink's connection, a reader thread that keeps the
//! [`Telemetry`] and hands out [`Event`]s, a heartbeat of our own at 1 Hz (a companion
//! computer, `MAV_TYPE_ONBOARD_CONTROLLER`), and commands sent by the MAVLink command protocol:
//! each `COMMAND_LONG` or `COMMAND_INT` waits for its `COMMAND_ACK`, is sent again (with
//! `confirmation` counting up) when none comes, and a refusal is an error that names the
//! firmware's result code and what it said in its status texts.

use super::telemetry::{Event, Telemetry};
use mavlink::dialects::ardupilotmega::*;
use mavlink::{MavConnection, MavHeader};
use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// How long a command waits for its `COMMAND_ACK` before it is sent again.
pub const ACK_WAIT: Duration = Duration::from_millis(1000);
/// How many times a command is sent before it is given up.
pub const TRIES: u8 = 3;
/// How long a command the autopilot answered `IN_PROGRESS` may take.
const IN_PROGRESS_WAIT: Duration = Duration::from_secs(10);

/// Why the link or a command failed.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// The link could not be opened.
    #[error("vehicle link {link}: {why}")]
    Open {
        /// The link as given.
        link: String,
        /// What went wrong.
        why: String,
    },
    /// The autopilot refused a command.
    #[error("the autopilot refused {command:?}: {result:?}{}", text.as_ref().map(|t| format!(" (it said: {t})")).unwrap_or_default())]
    Refused {
        /// The command.
        command: MavCmd,
        /// Its result code.
        result: MavResult,
        /// The autopilot's last status text, if it said one meanwhile.
        text: Option<String>,
    },
    /// No `COMMAND_ACK` came.
    #[error("the autopilot never answered {command:?} ({tries} tries, {wait:?} each)")]
    NoAnswer {
        /// The command.
        command: MavCmd,
        /// How many times it was sent.
        tries: u8,
        /// How long each waited.
        wait: Duration,
    },
    /// Sending failed.
    #[error("could not send {what} to the autopilot: {why}")]
    Send {
        /// What.
        what: String,
        /// Why.
        why: String,
    },
}

/// The open link.
pub struct Link {
    conn: Arc<mavlink::Connection<MavMessage>>,
    telemetry: Arc<Mutex<Telemetry>>,
    events: tokio::sync::broadcast::Sender<Event>,
    texts: Arc<Mutex<VecDeque<String>>>,
    stop: Arc<AtomicBool>,
    header: MavHeader,
    confirmation: Mutex<u8>,
}

/// Our own system id on the link (ground stations are 255; a companion computer shares its
/// vehicle's system id as a rule, but agcvg's agent is a system of its own until it knows it).
const OUR_SYSTEM: u32 = 245;
/// `MAV_COMP_ID_ONBOARD_COMPUTER`.
const OUR_COMPONENT: u8 = 191;

impl Link {
    /// Opens `link` (`udpin:`, `udpout:`, `tcpin:`, `tcpout:` as rust-mavlink names them) and
    /// starts listening and sending our heartbeat.
    pub fn open(link: &str) -> Result<Link, LinkError> {
        let conn = mavlink::connect::<MavMessage>(link).map_err(|e| LinkError::Open {
            link: link.into(),
            why: e.to_string(),
        })?;
        let conn = Arc::new(conn);
        let telemetry = Arc::new(Mutex::new(Telemetry::default()));
        let (events, _) = tokio::sync::broadcast::channel(256);
        let texts = Arc::new(Mutex::new(VecDeque::new()));
        let stop = Arc::new(AtomicBool::new(false));
        let header = MavHeader {
            system_id: OUR_SYSTEM,
            component_id: OUR_COMPONENT,
            sequence: 0,
        };
        {
            let (conn, telemetry, events, texts, stop) = (
                conn.clone(),
                telemetry.clone(),
                events.clone(),
                texts.clone(),
                stop.clone(),
            );
            std::thread::spawn(move || read(&conn, &telemetry, &events, &texts, &stop));
        }
        {
            let (conn, stop) = (conn.clone(), stop.clone());
            std::thread::spawn(move || {
                while !stop.load(Ordering::Relaxed) {
                    let hb = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
                        custom_mode: 0,
                        mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
                        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
                        base_mode: MavModeFlag::empty(),
                        system_status: MavState::MAV_STATE_ACTIVE,
                        mavlink_version: 3,
                    });
                    let _ = conn.send(&header, &hb);
                    std::thread::sleep(Duration::from_secs(1));
                }
            });
        }
        Ok(Link {
            conn,
            telemetry,
            events,
            texts,
            stop,
            header,
            confirmation: Mutex::new(0),
        })
    }

    /// What the autopilot last said.
    pub fn telemetry(&self) -> Telemetry {
        lock(&self.telemetry).clone()
    }

    /// Hears every event from now on.
    pub fn events(&self) -> tokio::sync::broadcast::Receiver<Event> {
        self.events.subscribe()
    }

    /// The autopilot's status texts since the last call.
    pub fn take_texts(&self) -> Vec<String> {
        lock(&self.texts).drain(..).collect()
    }

    /// Sends one message.
    pub fn send(&self, msg: &MavMessage) -> Result<(), LinkError> {
        self.conn
            .send(&self.header, msg)
            .map(|_| ())
            .map_err(|e| LinkError::Send {
                what: msg_name(msg),
                why: e.to_string(),
            })
    }

    fn target(&self) -> (u8, u8) {
        lock(&self.telemetry)
            .heartbeat
            .map_or((1, 1), |h| (h.system, h.component))
    }

    /// `COMMAND_LONG` by the command protocol: answered `ACCEPTED`, or an error.
    pub async fn command_long(&self, command: MavCmd, p: [f32; 7]) -> Result<(), LinkError> {
        let (target_system, target_component) = self.target();
        self.by_protocol(command, |confirmation| {
            MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
                param1: p[0],
                param2: p[1],
                param3: p[2],
                param4: p[3],
                param5: p[4],
                param6: p[5],
                param7: p[6],
                command,
                target_system,
                target_component,
                confirmation,
            })
        })
        .await
    }

    /// `COMMAND_INT` (a position in `frame`: `x`, `y` in 1e-7 degrees, `z` m) by the command
    /// protocol.
    pub async fn command_int(
        &self,
        command: MavCmd,
        frame: MavFrame,
        p: [f32; 4],
        (x, y, z): (i32, i32, f32),
    ) -> Result<(), LinkError> {
        let (target_system, target_component) = self.target();
        self.by_protocol(command, |_| {
            MavMessage::COMMAND_INT(COMMAND_INT_DATA {
                param1: p[0],
                param2: p[1],
                param3: p[2],
                param4: p[3],
                x,
                y,
                z,
                command,
                target_system,
                target_component,
                frame,
                current: 0,
                autocontinue: 0,
            })
        })
        .await
    }

    /// Sends `make(confirmation)` until its ack comes, at most [`TRIES`] times.
    async fn by_protocol(
        &self,
        command: MavCmd,
        make: impl Fn(u8) -> MavMessage,
    ) -> Result<(), LinkError> {
        let mut events = self.events();
        let _ = self.take_texts();
        for attempt in 0..TRIES {
            let confirmation = {
                let mut c = lock(&self.confirmation);
                *c = if attempt == 0 { 0 } else { c.wrapping_add(1) };
                *c
            };
            self.send(&make(confirmation))?;
            let mut wait = ACK_WAIT;
            loop {
                let got = tokio::time::timeout(wait, async {
                    loop {
                        match events.recv().await {
                            Ok(Event::Ack(c, r)) if c == command => return Some(r),
                            Ok(_) | Err(tokio::sync::broadcast::error::RecvError::Lagged(_)) => {}
                            Err(_) => return None,
                        }
                    }
                })
                .await;
                match got {
                    Ok(Some(MavResult::MAV_RESULT_ACCEPTED)) => return Ok(()),
                    Ok(Some(MavResult::MAV_RESULT_IN_PROGRESS)) => wait = IN_PROGRESS_WAIT,
                    Ok(Some(result)) => {
                        // The reason comes as a status text, often just after the ack.
                        tokio::time::sleep(Duration::from_millis(100)).await;
                        return Err(LinkError::Refused {
                            command,
                            result,
                            text: self.take_texts().pop(),
                        });
                    }
                    Ok(None) | Err(_) => break,
                }
            }
            tracing::debug!(?command, attempt, "no COMMAND_ACK yet: sending it again");
        }
        Err(LinkError::NoAnswer {
            command,
            tries: TRIES,
            wait: ACK_WAIT,
        })
    }
}

impl Drop for Link {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
    }
}

/// The reader thread: every message into the telemetry; events out; status texts logged.
fn read(
    conn: &mavlink::Connection<MavMessage>,
    telemetry: &Mutex<Telemetry>,
    events: &tokio::sync::broadcast::Sender<Event>,
    texts: &Mutex<VecDeque<String>>,
    stop: &AtomicBool,
) {
    while !stop.load(Ordering::Relaxed) {
        match conn.recv() {
            Ok((header, msg)) => {
                let event = lock(telemetry).update(&header, &msg);
                if let Some(e) = event {
                    if let Event::Text(severity, text) = &e {
                        tracing::info!(?severity, "autopilot: {text}");
                        let mut t = lock(texts);
                        if t.len() == 32 {
                            t.pop_front();
                        }
                        t.push_back(text.clone());
                    }
                    let _ = events.send(e);
                }
            }
            Err(mavlink::error::MessageReadError::Io(e))
                if e.kind() == std::io::ErrorKind::UnexpectedEof =>
            {
                tracing::warn!("the vehicle link closed");
                return;
            }
            Err(e) => {
                tracing::debug!(error = %e, "an unreadable MAVLink frame skipped");
                std::thread::sleep(Duration::from_millis(5));
            }
        }
    }
}

fn msg_name(msg: &MavMessage) -> String {
    let s = format!("{msg:?}");
    s.split('(').next().unwrap_or("a message").to_string()
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}
