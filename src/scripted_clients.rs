//! `excaval drive`: scripted trainees driving a running server over the real
//! protocol, for demos, load tests and CI.

use std::collections::HashMap;
use std::time::{Duration, Instant};

use futures_util::{SinkExt, StreamExt};
use serde::Serialize;
use tokio_tungstenite::tungstenite::Message;

use crate::api::protocol::{ClientMsg, ServerMsg, VERSION};
use crate::operators::{Observation, ScriptedOperator, Style};
use crate::ppo::pilot::PolicyPilot;
use crate::sim::{BodyPose, ExerciseEvent, JointState, SimEvent};

/// Driving settings.
#[derive(Debug, Clone)]
pub struct DriveConfig {
    /// WebSocket URL, e.g. `ws://127.0.0.1:8080/ws`.
    pub url: String,
    /// Operator style.
    pub style: Style,
    /// Concurrent sessions.
    pub sessions: usize,
    /// Course seed of session `k` is `seed + k`.
    pub seed: u64,
    /// Give up on a session after this long.
    pub timeout: Duration,
    /// Drive as this trainee (every session); `None`: `driver-<style>-<k>`,
    /// which a server admits only with open enrolment.
    pub trainee: Option<String>,
    /// The trainee's credential, sent in `hello`.
    pub credential: Option<String>,
    /// Drive with this trained policy instead of the scripted `style`; the
    /// session is ended once the policy's episode would end (every goal or
    /// its step limit).
    pub policy: Option<std::sync::Arc<crate::ppo::PolicyFile>>,
}

/// What one driven session saw.
#[derive(Debug, Clone, Serialize)]
pub struct DrivenSession {
    /// Session id from `welcome`.
    pub session_id: String,
    /// `summary` status.
    pub status: String,
    /// Final rubric total.
    pub score: f64,
    /// Steps simulated.
    pub steps: u64,
    /// `state` frames received.
    pub states: u64,
    /// Setpoint → first `state` reflecting it, ms, per setpoint.
    pub latencies_ms: Vec<f64>,
    /// The session's learned scores from `summary` (`None` rubric-only).
    pub learned: Option<crate::api::protocol::LearnedSession>,
    /// `score` frames that carried a learned score.
    pub learned_frames: u64,
    /// Goals a policy reached by its own rule (driving with `policy`).
    pub policy_goals: Option<usize>,
}

/// Errors driving.
#[derive(Debug, thiserror::Error)]
pub enum DriveError {
    /// Connecting or talking to the server failed.
    #[error("session {index}: {message}")]
    Session {
        /// Session index.
        index: usize,
        /// What went wrong.
        message: String,
    },
}

/// Drive `config.sessions` sessions concurrently to their ends.
pub async fn run(config: &DriveConfig) -> Result<Vec<DrivenSession>, DriveError> {
    let tasks: Vec<_> = (0..config.sessions)
        .map(|k| {
            let c = config.clone();
            tokio::spawn(async move { tokio::time::timeout(c.timeout, one(&c, k)).await })
        })
        .collect();
    let mut out = Vec::new();
    for (index, t) in tasks.into_iter().enumerate() {
        let r = t.await.map_err(|e| DriveError::Session {
            index,
            message: e.to_string(),
        })?;
        let r = r.map_err(|_| DriveError::Session {
            index,
            message: "timed out".into(),
        })?;
        out.push(r.map_err(|message| DriveError::Session { index, message })?);
    }
    Ok(out)
}

/// Fold a `state` frame's bodies (those that moved) into the latest pose
/// of every body seen.
fn merge_poses(known: &mut Vec<BodyPose>, frame: Vec<BodyPose>) {
    for b in frame {
        match known.iter_mut().find(|k| k.body == b.body) {
            Some(k) => *k = b,
            None => known.push(b),
        }
    }
}

/// The driver's name in trainee ids: the style, or `policy`.
fn pilot_name(c: &DriveConfig) -> &'static str {
    if c.policy.is_some() {
        "policy"
    } else {
        c.style.name()
    }
}

async fn one(c: &DriveConfig, k: usize) -> Result<DrivenSession, String> {
    let config = tokio_tungstenite::tungstenite::protocol::WebSocketConfig::default()
        .read_buffer_size(crate::api::protocol::READ_BUFFER_BYTES);
    let (ws, _) = tokio_tungstenite::connect_async_with_config(c.url.as_str(), Some(config), true)
        .await
        .map_err(|e| format!("connecting: {e}"))?;
    let (mut tx, mut rx) = ws.split();
    let hello = ClientMsg::Hello {
        v: VERSION,
        trainee_id: c
            .trainee
            .clone()
            .unwrap_or_else(|| format!("driver-{}-{k}", pilot_name(c))),
        name: format!("Scripted {} {k}", pilot_name(c)),
        exercise: "arc_swipe".into(),
        seed: Some(c.seed + k as u64),
        credential: c.credential.clone(),
        // `drive --policy` pilots from the client side, over the protocol.
        pilot: None,
    };
    let text = |m: &ClientMsg| serde_json::to_string(m).map_err(|e| e.to_string());
    tx.send(Message::Text(text(&hello)?.into()))
        .await
        .map_err(|e| e.to_string())?;
    let mut operator: Option<(ScriptedOperator, crate::sim::Course)> = None;
    let mut pilot: Option<PolicyPilot> = None;
    // Every body's latest pose: `state` frames carry only the bodies that
    // moved since the client's last frame, a policy needs them all.
    let mut poses: Vec<BodyPose> = Vec::new();
    let mut ended = false;
    let (mut session_id, mut seq, mut next_gate, mut states) = (String::new(), 0u64, 0usize, 0u64);
    let mut last_time = 0.0;
    let mut sent: HashMap<u64, Instant> = HashMap::new();
    let mut latencies = Vec::new();
    let mut learned_frames = 0u64;
    // The engine speed of the latest score frame (state frames carry none).
    let mut engine_rpm = 0.0;
    let mut restarts = 0.0;
    while let Some(msg) = rx.next().await {
        let msg = msg.map_err(|e| e.to_string())?;
        let Message::Text(t) = msg else { continue };
        let server: ServerMsg =
            serde_json::from_str(&t).map_err(|e| format!("bad server message: {e}"))?;
        match server {
            ServerMsg::Welcome {
                session_id: id,
                course,
                ..
            } => {
                session_id = id;
                if let Some(file) = &c.policy {
                    pilot =
                        Some(PolicyPilot::new(file, (*course).clone()).map_err(|e| e.to_string())?);
                }
                operator = Some((ScriptedOperator::new(c.style, &course), *course));
            }
            ServerMsg::State {
                time,
                seq: applied,
                joints,
                tip,
                bodies,
                ..
            } => {
                states += 1;
                if let Some(at) = sent.remove(&applied) {
                    latencies.push(at.elapsed().as_secs_f64() * 1e3);
                }
                sent.retain(|s, _| *s > applied);
                let Some((op, course)) = operator.as_mut() else {
                    continue;
                };
                let joints: [JointState; 4] = joints;
                let obs = Observation {
                    course,
                    time,
                    joints: &joints,
                    tip,
                    next_gate,
                    engine_rpm,
                    restarts,
                };
                let dt = (time - last_time).max(1e-3);
                last_time = time;
                let sp = match pilot.as_mut() {
                    Some(p) => {
                        if p.finished() && !ended {
                            ended = true;
                            let end = ClientMsg::End { v: VERSION };
                            tx.send(Message::Text(text(&end)?.into()))
                                .await
                                .map_err(|e| e.to_string())?;
                        }
                        merge_poses(&mut poses, bodies);
                        match p.on_state(time, &joints, tip, &poses, engine_rpm) {
                            Some(sp) => sp,
                            None => continue,
                        }
                    }
                    None => op.act(&obs, dt),
                };
                seq += 1;
                let m = ClientMsg::Setpoints {
                    v: VERSION,
                    seq,
                    swing: sp.swing,
                    boom: sp.boom,
                    stick: sp.stick,
                    bucket: sp.bucket,
                    engine_speed: sp.engine_speed,
                };
                sent.insert(seq, Instant::now());
                tx.send(Message::Text(text(&m)?.into()))
                    .await
                    .map_err(|e| e.to_string())?;
            }
            ServerMsg::Event {
                event: SimEvent::Exercise { event },
                ..
            } => match event {
                ExerciseEvent::GatePassed { gate } => {
                    next_gate = gate + 1;
                    if let Some(p) = pilot.as_mut() {
                        p.on_exercise_event(&event);
                    }
                }
                ExerciseEvent::ArcRestarted { expected_gate, .. } => {
                    next_gate = expected_gate;
                    restarts += 1.0;
                    if let Some(p) = pilot.as_mut() {
                        p.on_exercise_event(&event);
                    }
                }
                _ => {}
            },
            ServerMsg::Score {
                learned, metrics, ..
            } => {
                engine_rpm = metrics.engine_rpm;
                learned_frames += u64::from(learned.is_some());
            }
            ServerMsg::Summary {
                status,
                score,
                steps,
                learned,
                ..
            } => {
                let _ = tx.close().await;
                return Ok(DrivenSession {
                    session_id,
                    status: status.to_string(),
                    score,
                    steps,
                    states,
                    learned,
                    learned_frames,
                    latencies_ms: latencies,
                    policy_goals: pilot.as_ref().map(PolicyPilot::goals),
                });
            }
            ServerMsg::Error { code, message, .. } => {
                return Err(format!("server error {code}: {message}"))
            }
            _ => {}
        }
    }
    Err("the server closed before the summary".into())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::BodyId;

    fn pose(body: BodyId, x: f32) -> BodyPose {
        BodyPose {
            body,
            position: [x, 0.0, 0.0],
            rotation: [0.0, 0.0, 0.0, 1.0],
        }
    }

    #[test]
    fn a_body_missing_from_a_frame_keeps_its_last_pose() {
        let mut known = Vec::new();
        merge_poses(
            &mut known,
            vec![pose(BodyId::Boom, 1.0), pose(BodyId::Stick, 2.0)],
        );
        merge_poses(&mut known, vec![pose(BodyId::Stick, 3.0)]);
        assert_eq!(
            known,
            vec![pose(BodyId::Boom, 1.0), pose(BodyId::Stick, 3.0)]
        );
    }
}
