//! One WebSocket connection, generic over its `Sink`/`Stream` halves so it
//! runs the same over a real socket and over in-memory channels in tests.
//!
//! The first message must be `hello` (within [`HELLO_TIMEOUT`]); then
//! setpoints and controls go to the live session and its messages come back.
//! Bad input gets an `error` message and the session goes on: malformed or
//! misspelt messages, wrong types, values out of their domain, frames over
//! 64 KiB, binary frames, and floods (over 200 messages in a second: the
//! excess of that second is dropped, with one `error`). A `hello` naming a
//! policy the server does not offer (`pilot`) gets `invalid` and opens
//! nothing; the client may say `hello` again.

use std::time::Duration;

use axum::extract::ws::{CloseFrame, Message};
use futures_util::{Sink, SinkExt, Stream, StreamExt};
use tokio::time::Instant;

use super::admission::{Admission, Refusal};
use crate::api::protocol::{decode, ClientMsg, ErrorCode, ServerMsg, MAX_MESSAGES_PER_SECOND};
use crate::live::LiveError;
use crate::live::{Control, Hub, SessionHandle};
use crate::sim::Setpoints;

/// How long a client may take to say `hello`.
pub const HELLO_TIMEOUT: Duration = Duration::from_secs(10);

/// Close codes (RFC 6455 §7.4.1).
pub mod close {
    /// Normal closure: the session ended.
    pub const NORMAL: u16 = 1000;
    /// Going away: the server is stopping.
    pub const GOING_AWAY: u16 = 1001;
    /// Protocol error: a frame the WebSocket protocol does not allow.
    pub const PROTOCOL: u16 = 1002;
    /// Policy violation: no `hello` in time, or not admitted.
    pub const POLICY: u16 = 1008;
    /// Message too big: a frame over the codec's limit.
    pub const TOO_BIG: u16 = 1009;
    /// Try again later: the server runs as many sessions as it may.
    pub const TRY_AGAIN_LATER: u16 = 1013;
}

/// The close code for a read error of the socket: 1009 for a frame over
/// the size limit, 1002 for a protocol violation, `None` when the
/// connection itself is gone (nothing can be sent).
fn close_code_for<E: std::fmt::Display + 'static>(error: &E) -> Option<u16> {
    use tokio_tungstenite::tungstenite::Error as WsError;
    let any: &dyn std::any::Any = error;
    // Over a real socket the error is axum's, wrapping tungstenite's.
    let inner = any
        .downcast_ref::<axum::Error>()
        .and_then(|e| std::error::Error::source(e))
        .and_then(|e| e.downcast_ref::<WsError>());
    match inner {
        Some(WsError::Capacity(_)) => Some(close::TOO_BIG),
        Some(WsError::Protocol(_) | WsError::Utf8(_)) => Some(close::PROTOCOL),
        _ => None,
    }
}

/// End a connection after a read error: a close frame with its code when
/// the socket can still carry one.
async fn fail<S, E>(tx: &mut S, error: &E)
where
    S: Sink<Message> + Unpin,
    E: std::fmt::Display + 'static,
{
    if let Some(code) = close_code_for(error) {
        let reason = if code == close::TOO_BIG {
            "frame too large"
        } else {
            "protocol error"
        };
        close(tx, code, reason).await;
    }
}

async fn send<S>(tx: &mut S, msg: &ServerMsg) -> bool
where
    S: Sink<Message> + Unpin,
{
    match serde_json::to_string(msg) {
        Ok(text) => tx.send(Message::Text(text.into())).await.is_ok(),
        Err(_) => true,
    }
}

async fn close<S>(tx: &mut S, code: u16, reason: &str)
where
    S: Sink<Message> + Unpin,
{
    let _ = tx
        .send(Message::Close(Some(CloseFrame {
            code,
            reason: reason.into(),
        })))
        .await;
}

/// The body poses this client last received, so each `state` frame carries
/// only the bodies that moved since (resting props cost nothing), and every
/// [`FULL_STATE_EVERY`]th frame all of them.
#[derive(Default)]
struct SentPoses {
    last: Vec<crate::sim::BodyPose>,
    frames: u64,
}

/// Every this many `state` frames, all bodies are sent.
pub const FULL_STATE_EVERY: u64 = 30;

impl SentPoses {
    fn delta(&mut self, state: &ServerMsg) -> Option<ServerMsg> {
        let ServerMsg::State {
            v,
            step,
            time,
            seq,
            joints,
            tip,
            bodies,
        } = state
        else {
            return None;
        };
        let full = self.frames % FULL_STATE_EVERY == 0 || self.last.len() != bodies.len();
        self.frames += 1;
        let moved: Vec<crate::sim::BodyPose> = if full {
            bodies.clone()
        } else {
            bodies
                .iter()
                .zip(&self.last)
                .filter(|(now, before)| now != before)
                .map(|(now, _)| *now)
                .collect()
        };
        self.last.clone_from(bodies);
        Some(ServerMsg::State {
            v: *v,
            step: *step,
            time: *time,
            seq: *seq,
            joints: *joints,
            tip: *tip,
            bodies: moved,
        })
    }
}

/// Flood guard: a fixed one-second window.
struct Flood {
    window: Instant,
    count: u32,
    warned: bool,
}

impl Flood {
    fn new() -> Self {
        Self {
            window: Instant::now(),
            count: 0,
            warned: false,
        }
    }
    /// Whether this message is within the limit; the second value asks for a warning.
    fn admit(&mut self) -> (bool, bool) {
        if self.window.elapsed() >= Duration::from_secs(1) {
            *self = Self::new();
        }
        self.count += 1;
        if self.count <= MAX_MESSAGES_PER_SECOND {
            return (true, false);
        }
        let warn = !self.warned;
        self.warned = true;
        (false, warn)
    }
}

/// Serve one connection until the session ends or the client goes away;
/// `admission` decides who may open a session.
pub async fn serve<S, R, E>(mut tx: S, mut rx: R, hub: Hub, admission: Admission)
where
    S: Sink<Message> + Unpin,
    R: Stream<Item = Result<Message, E>> + Unpin,
    E: std::fmt::Display + 'static,
{
    let Some(mut session) = hello(&mut tx, &mut rx, &hub, &admission).await else {
        return;
    };
    let mut flood = Flood::new();
    let mut poses = SentPoses::default();
    // False once the session's tick side is gone (its summary, if any, is
    // already queued on `reliable`).
    let mut state_open = true;
    loop {
        tokio::select! {
            incoming = rx.next() => {
                let message = match incoming {
                    Some(Ok(m)) => m,
                    Some(Err(e)) => return fail(&mut tx, &e).await,
                    None => return,
                };
                let (admitted, warn) = flood.admit();
                if warn && !send(&mut tx, &ServerMsg::error(ErrorCode::Flood, format!("over {MAX_MESSAGES_PER_SECOND} messages per second; the excess is dropped"))).await {
                    return;
                }
                if !admitted {
                    continue;
                }
                match message {
                    Message::Text(text) => match decode(&text) {
                        Ok(ClientMsg::Setpoints { seq, swing, boom, stick, bucket, engine_speed, .. }) => {
                            session.set(Setpoints { swing, boom, stick, bucket, engine_speed }, seq);
                        }
                        Ok(ClientMsg::Pause { .. }) => session.control(Control::Pause),
                        Ok(ClientMsg::Resume { .. }) => session.control(Control::Resume),
                        Ok(ClientMsg::Restart { .. }) => session.control(Control::Restart),
                        Ok(ClientMsg::End { .. }) => session.control(Control::End),
                        Ok(ClientMsg::Hello { .. }) => {
                            if !send(&mut tx, &ServerMsg::error(ErrorCode::Unexpected, "this connection already has a session")).await {
                                return;
                            }
                        }
                        Err(e) => {
                            if !send(&mut tx, &ServerMsg::error(e.code(), e.to_string())).await {
                                return;
                            }
                        }
                    },
                    Message::Binary(_) => {
                        if !send(&mut tx, &ServerMsg::error(ErrorCode::Malformed, "binary frames are not part of the protocol; send JSON text")).await {
                            return;
                        }
                    }
                    Message::Close(_) => return,
                    Message::Ping(_) | Message::Pong(_) => {}
                }
            }
            out = session.reliable.recv() => {
                let Some(msg) = out else {
                    // The session is gone without a summary reaching this
                    // client: the server is stopping, or the client fell so
                    // far behind that its queue filled (the session is stored
                    // as interrupted either way).
                    close(&mut tx, close::GOING_AWAY, "session closed").await;
                    return;
                };
                // The last summary is one that no next attempt follows.
                let last = matches!(msg, ServerMsg::Summary { restarting: false, .. });
                if matches!(msg, ServerMsg::Welcome { .. }) {
                    // A restarted session starts over with a full frame.
                    poses = SentPoses::default();
                }
                if !send(&mut tx, &msg).await {
                    return;
                }
                if last {
                    close(&mut tx, close::NORMAL, "session ended").await;
                    drain_until_close(&mut rx).await;
                    return;
                }
            }
            frame = session.state.next(), if state_open => {
                let Some(state) = frame else {
                    state_open = false;
                    continue;
                };
                if let Some(delta) = poses.delta(&state) {
                    if !send(&mut tx, &delta).await {
                        return;
                    }
                }
            }
        }
    }
}

/// Complete the closing handshake: wait (briefly) for the client's close.
async fn drain_until_close<R, E>(rx: &mut R)
where
    R: Stream<Item = Result<Message, E>> + Unpin,
{
    let _ = tokio::time::timeout(Duration::from_secs(2), async {
        while let Some(Ok(m)) = rx.next().await {
            if matches!(m, Message::Close(_)) {
                break;
            }
        }
    })
    .await;
}

async fn hello<S, R, E>(
    tx: &mut S,
    rx: &mut R,
    hub: &Hub,
    admission: &Admission,
) -> Option<SessionHandle>
where
    S: Sink<Message> + Unpin,
    R: Stream<Item = Result<Message, E>> + Unpin,
    E: std::fmt::Display + 'static,
{
    let deadline = Instant::now() + HELLO_TIMEOUT;
    loop {
        let next = tokio::time::timeout_at(deadline, rx.next()).await;
        let message = match next {
            Err(_) => {
                let _ = send(
                    tx,
                    &ServerMsg::error(ErrorCode::Timeout, "no hello within 10 s"),
                )
                .await;
                close(tx, close::POLICY, "no hello").await;
                return None;
            }
            Ok(None) => return None,
            Ok(Some(Err(e))) => {
                fail(tx, &e).await;
                return None;
            }
            Ok(Some(Ok(m))) => m,
        };
        let text = match message {
            Message::Text(t) => t,
            Message::Close(_) => return None,
            Message::Ping(_) | Message::Pong(_) => continue,
            Message::Binary(_) => {
                send(
                    tx,
                    &ServerMsg::error(ErrorCode::Malformed, "send JSON text"),
                )
                .await;
                continue;
            }
        };
        match decode(&text) {
            Ok(ClientMsg::Hello {
                trainee_id,
                name,
                seed,
                credential,
                pilot,
                ..
            }) => {
                if let Err(refusal) = admission.admit(&trainee_id, credential.as_deref()).await {
                    let (code, message) = match refusal {
                        Refusal::Unauthorized(why) => (ErrorCode::Unauthorized, why),
                        Refusal::Internal => (
                            ErrorCode::Internal,
                            "could not check the trainee; try again".to_string(),
                        ),
                    };
                    let _ = send(tx, &ServerMsg::error(code, message)).await;
                    close(tx, close::POLICY, "not admitted").await;
                    return None;
                }
                match hub.open(&trainee_id, &name, seed, pilot.as_deref()) {
                    Ok(h) => return Some(h),
                    // No session opened; the client may say hello again.
                    Err(e @ LiveError::UnknownPilot(_)) => {
                        if !send(tx, &ServerMsg::error(ErrorCode::Invalid, e.to_string())).await {
                            return None;
                        }
                    }
                    Err(e) => {
                        let (code, close_code) = match e {
                            LiveError::Capacity { .. } => {
                                (ErrorCode::Capacity, close::TRY_AGAIN_LATER)
                            }
                            _ => (ErrorCode::Unavailable, close::GOING_AWAY),
                        };
                        let _ = send(tx, &ServerMsg::error(code, e.to_string())).await;
                        close(tx, close_code, "unavailable").await;
                        return None;
                    }
                }
            }
            Ok(_) => {
                if !send(
                    tx,
                    &ServerMsg::error(ErrorCode::ExpectedHello, "the first message must be hello"),
                )
                .await
                {
                    return None;
                }
            }
            Err(e) => {
                if !send(tx, &ServerMsg::error(e.code(), e.to_string())).await {
                    return None;
                }
            }
        }
    }
}
