//! The live WebSocket protocol, version 1 (`docs/protocol.md` has an example
//! of every message). JSON text frames; every message carries `"v": 1` and a
//! `"type"`.

use serde::{Deserialize, Serialize};

use crate::sim::course::Course;
use crate::sim::machine::PartBox;
use crate::sim::{BodyPose, JointState, Metrics, SimEvent};
use crate::storage::SessionStatus;

/// Protocol version.
pub const VERSION: u32 = 1;
/// WebSocket read buffer per connection, bytes. tungstenite zero-fills its
/// read buffer up to this size before every socket read (128 KiB by
/// default): with hundreds of connections that memset was a tenth of the
/// server's CPU. Our frames are small; larger ones still grow the buffer.
pub const READ_BUFFER_BYTES: usize = 8 * 1024;
/// Largest accepted client frame, bytes.
pub const MAX_FRAME_BYTES: usize = 64 * 1024;
/// Most client messages accepted per second before the flood guard closes.
pub const MAX_MESSAGES_PER_SECOND: u32 = 200;

/// A client → server message.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum ClientMsg {
    /// Open a session.
    Hello {
        /// Protocol version.
        v: u32,
        /// Trainee identifier (1–64 characters of `A-Za-z0-9_.-`).
        trainee_id: String,
        /// Display name.
        name: String,
        /// Exercise; only `arc_swipe`.
        exercise: String,
        /// Course seed; a random one when absent.
        #[serde(default)]
        seed: Option<u64>,
        /// The trainee's credential from enrolment (required for an
        /// enrolled trainee, and for everyone unless the server runs
        /// `--open-enrolment`). Added in v1 without a version bump: old
        /// clients that omit it still decode.
        #[serde(default)]
        credential: Option<String>,
        /// A policy of `GET /api/policies` to drive the session (the
        /// client watches; its setpoints are ignored). Added in v1 without
        /// a version bump: old clients that omit it still decode.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        pilot: Option<String>,
    },
    /// Joystick setpoints, each in [−1, 1].
    Setpoints {
        /// Protocol version.
        v: u32,
        /// Client sequence number, increasing.
        seq: u64,
        /// Swing, + counter-clockwise.
        swing: f64,
        /// Boom, + up.
        boom: f64,
        /// Stick, + out.
        stick: f64,
        /// Bucket, + open.
        bucket: f64,
        /// The engine-speed dial, rpm (snapped to the nearest detent of
        /// `welcome.engine_dial`); absent leaves the dial where it is. Added
        /// in v1 without a version bump: old clients that omit it still
        /// decode, and their sessions run at the default setting.
        #[serde(default)]
        engine_speed: Option<f64>,
    },
    /// Freeze the simulation.
    Pause {
        /// Protocol version.
        v: u32,
    },
    /// Continue after `pause`.
    Resume {
        /// Protocol version.
        v: u32,
    },
    /// Start the exercise over (same seed); the previous attempt is stored as ended.
    Restart {
        /// Protocol version.
        v: u32,
    },
    /// End the session now.
    End {
        /// Protocol version.
        v: u32,
    },
}

impl ClientMsg {
    /// The message's protocol version.
    pub fn version(&self) -> u32 {
        match self {
            ClientMsg::Hello { v, .. }
            | ClientMsg::Setpoints { v, .. }
            | ClientMsg::Pause { v }
            | ClientMsg::Resume { v }
            | ClientMsg::Restart { v }
            | ClientMsg::End { v } => *v,
        }
    }
}

/// The machine as the HUD draws it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MachineDescription {
    /// Collision boxes in their body frames.
    pub shapes: Vec<PartBox>,
    /// Joint ranges `[min, max]`, rad (swing unlimited: ±1e9).
    pub joint_limits: [[f64; 2]; 4],
}

impl MachineDescription {
    /// The simulated machine.
    pub fn current() -> Self {
        let limits = crate::sim::machine::JOINT_LIMITS.map(|[a, b]| [a.max(-1e9), b.min(1e9)]);
        Self {
            shapes: crate::sim::machine::SHAPES.to_vec(),
            joint_limits: limits,
        }
    }
}

/// The engine-speed dial a client can turn (`setpoints.engine_speed`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EngineDial {
    /// Detents, rpm, ascending.
    pub settings_rpm: Vec<f64>,
    /// The setting a session starts at, rpm.
    pub default_rpm: f64,
}

impl EngineDial {
    /// The dial of an engine.
    pub fn of(spec: &crate::sim::engine::EngineSpec) -> Self {
        Self {
            settings_rpm: spec.speed_settings.clone(),
            default_rpm: spec.default_setting,
        }
    }
}

/// The highest engine speed a client may ask for, rpm: a larger value is a
/// client bug, refused rather than snapped.
pub const MAX_ENGINE_SPEED_RPM: f64 = 10_000.0;

/// The rubric part of a score frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RubricScore {
    /// Running total, 0 … −100.
    pub total: f64,
    /// Change since the previous score frame.
    pub delta: f64,
}

/// The learned scores of the latest model point (`null` while the server
/// runs rubric-only or before the first point).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LearnedScore {
    /// Simulated time of the model point, s.
    pub time: f64,
    /// Dynamic display score, 0–100.
    pub dynamic: f64,
    /// Safety display score, 0–100.
    pub safety: f64,
    /// The paper's dynamic reward, 1 − KL_D.
    pub r_dynamic: f64,
    /// The paper's safety reward, 1 − KL_S.
    pub r_safety: f64,
    /// What pulls the dynamic score down, against the expert range.
    pub dynamic_advice: Option<String>,
    /// What cost the safety score.
    pub safety_advice: Option<String>,
}

impl From<&crate::score::StepScore> for LearnedScore {
    fn from(s: &crate::score::StepScore) -> Self {
        Self {
            time: s.time,
            dynamic: s.dynamic,
            safety: s.safety,
            r_dynamic: s.r_dynamic,
            r_safety: s.r_safety,
            dynamic_advice: s.dynamic_advice.clone(),
            safety_advice: s.safety_advice.clone(),
        }
    }
}

impl From<crate::score::StepScore> for LearnedScore {
    /// By value: the live path moves the advice out instead of cloning it.
    fn from(s: crate::score::StepScore) -> Self {
        Self {
            time: s.time,
            dynamic: s.dynamic,
            safety: s.safety,
            r_dynamic: s.r_dynamic,
            r_safety: s.r_safety,
            dynamic_advice: s.dynamic_advice,
            safety_advice: s.safety_advice,
        }
    }
}

/// A session's learned scores at its end.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LearnedSession {
    /// Mean dynamic display score, 0–100.
    pub dynamic: f64,
    /// Mean safety display score, 0–100.
    pub safety: f64,
    /// The session's learned score, the mean of the two.
    pub learned: f64,
    /// Model points scored.
    pub points: usize,
}

impl From<&crate::score::SessionScore> for LearnedSession {
    fn from(s: &crate::score::SessionScore) -> Self {
        Self {
            dynamic: s.dynamic,
            safety: s.safety,
            learned: s.learned,
            points: s.points,
        }
    }
}

/// A server → client message.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum ServerMsg {
    /// The session is open.
    Welcome {
        /// Protocol version.
        v: u32,
        /// Session id.
        session_id: String,
        /// Token that drives this session and reads its report (bearer).
        session_token: String,
        /// Course seed.
        seed: u64,
        /// Physics step, s.
        dt: f64,
        /// `state` frames per second.
        state_hz: f64,
        /// `score` frames per second.
        score_hz: f64,
        /// The course to draw (boxed: the largest field of the largest
        /// message, sent once a session).
        course: Box<Course>,
        /// The machine to draw.
        machine: MachineDescription,
        /// The engine-speed dial (added in v1; older clients ignore it).
        engine_dial: EngineDial,
        /// The learned scorer's model configuration, `null` rubric-only
        /// (added in v1; older clients ignore it).
        #[serde(default)]
        scorer: Option<crate::score::ModelConfig>,
        /// The policy driving this session (`hello.pilot`), absent when the
        /// client drives (added in v1; older clients ignore it).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        pilot: Option<String>,
    },
    /// Kinematic state, 30 Hz; may be dropped for a slow client.
    State {
        /// Protocol version.
        v: u32,
        /// Physics step.
        step: u64,
        /// Simulated time, s.
        time: f64,
        /// Latest setpoint sequence number applied.
        seq: u64,
        /// Swing, boom, stick, bucket.
        joints: [JointState; 4],
        /// Bucket teeth, world, m.
        tip: [f64; 3],
        /// Pose of every moving body.
        bodies: Vec<BodyPose>,
    },
    /// Scores and counters at the scoring rate; never dropped.
    Score {
        /// Protocol version.
        v: u32,
        /// Physics step.
        step: u64,
        /// Simulated time, s.
        time: f64,
        /// Rubric score.
        rubric: RubricScore,
        /// Learned scores; `null` until the scorer is loaded.
        learned: Option<LearnedScore>,
        /// Every metric, by Vortex name.
        metrics: Metrics,
    },
    /// Something happened; never dropped.
    Event {
        /// Protocol version.
        v: u32,
        /// Physics step.
        step: u64,
        /// Simulated time, s.
        time: f64,
        /// What.
        event: SimEvent,
    },
    /// The session ended; never dropped; the last message.
    Summary {
        /// Protocol version.
        v: u32,
        /// Session id.
        session_id: String,
        /// `completed`, `time_up`, `failed`, `ended` or `interrupted`.
        status: SessionStatus,
        /// Physics steps.
        steps: u64,
        /// Final rubric total.
        score: f64,
        /// Whether it is an expert session: completed, rubric total above −25.
        expert: bool,
        /// Final metrics.
        metrics: Metrics,
        /// The session's learned scores (`null` rubric-only).
        #[serde(default)]
        learned: Option<LearnedSession>,
        /// True when this attempt ended by a `restart`: a `welcome` of the
        /// next attempt follows on the same connection. False on the last
        /// summary, after which the server closes.
        #[serde(default)]
        restarting: bool,
    },
    /// A problem with the client's input; the session goes on unless the
    /// code says otherwise (`timeout`, `unauthorized`, `capacity`,
    /// `unavailable` are followed by a close).
    Error {
        /// Protocol version.
        v: u32,
        /// Machine-readable code.
        code: ErrorCode,
        /// Human-readable message.
        message: String,
    },
}

/// The code of an `error` message: every one the server sends.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ErrorCode {
    /// A frame over [`MAX_FRAME_BYTES`].
    TooLarge,
    /// Not a message of this protocol (bad JSON, unknown type or field,
    /// wrong type, a binary frame).
    Malformed,
    /// Another protocol version.
    Version,
    /// A value out of its domain.
    Invalid,
    /// Over [`MAX_MESSAGES_PER_SECOND`]; the excess is dropped.
    Flood,
    /// A second `hello` on a connection that has a session.
    Unexpected,
    /// The first message was not `hello`.
    ExpectedHello,
    /// No `hello` in time; the server closes.
    Timeout,
    /// The trainee is not enrolled or the credential is wrong; the server
    /// closes.
    Unauthorized,
    /// The server runs as many sessions as it may; try again later (closes).
    Capacity,
    /// The server is stopping or could not start the session (closes).
    Unavailable,
    /// Something failed inside the server; details are in its log only.
    Internal,
}

impl ErrorCode {
    /// The code as sent (`too_large`, `capacity`, …).
    pub fn as_str(self) -> &'static str {
        match self {
            ErrorCode::TooLarge => "too_large",
            ErrorCode::Malformed => "malformed",
            ErrorCode::Version => "version",
            ErrorCode::Invalid => "invalid",
            ErrorCode::Flood => "flood",
            ErrorCode::Unexpected => "unexpected",
            ErrorCode::ExpectedHello => "expected_hello",
            ErrorCode::Timeout => "timeout",
            ErrorCode::Unauthorized => "unauthorized",
            ErrorCode::Capacity => "capacity",
            ErrorCode::Unavailable => "unavailable",
            ErrorCode::Internal => "internal",
        }
    }
}

impl std::fmt::Display for ErrorCode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl ServerMsg {
    /// An `error` message.
    pub fn error(code: ErrorCode, message: impl Into<String>) -> Self {
        ServerMsg::Error {
            v: VERSION,
            code,
            message: message.into(),
        }
    }
}

/// Errors decoding a client frame.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum DecodeError {
    /// Over [`MAX_FRAME_BYTES`].
    #[error("frame of {0} bytes is over the 65536-byte limit")]
    TooLarge(usize),
    /// Not a message of this protocol.
    #[error("malformed message: {0}")]
    Malformed(String),
    /// Another protocol version.
    #[error("unsupported protocol version {0}; this server speaks 1")]
    Version(u32),
    /// A value out of its domain.
    #[error("invalid value: {0}")]
    Invalid(String),
}

impl DecodeError {
    /// The `error` message code.
    pub fn code(&self) -> ErrorCode {
        match self {
            DecodeError::TooLarge(_) => ErrorCode::TooLarge,
            DecodeError::Malformed(_) => ErrorCode::Malformed,
            DecodeError::Version(_) => ErrorCode::Version,
            DecodeError::Invalid(_) => ErrorCode::Invalid,
        }
    }
}

/// Decode and validate one client text frame.
pub fn decode(text: &str) -> Result<ClientMsg, DecodeError> {
    if text.len() > MAX_FRAME_BYTES {
        return Err(DecodeError::TooLarge(text.len()));
    }
    let msg: ClientMsg =
        serde_json::from_str(text).map_err(|e| DecodeError::Malformed(e.to_string()))?;
    if msg.version() != VERSION {
        return Err(DecodeError::Version(msg.version()));
    }
    if let ClientMsg::Hello {
        trainee_id,
        name,
        exercise,
        credential,
        pilot,
        ..
    } = &msg
    {
        crate::identity::check_id("trainee_id", trainee_id)
            .map_err(|e| DecodeError::Invalid(e.to_string()))?;
        if let Some(p) = pilot {
            crate::identity::check_id("pilot", p)
                .map_err(|e| DecodeError::Invalid(e.to_string()))?;
        }
        if name.chars().count() > 128 {
            return Err(DecodeError::Invalid("name is over 128 characters".into()));
        }
        if credential.as_ref().is_some_and(|c| c.len() > 64) {
            return Err(DecodeError::Invalid(
                "credential is over 64 characters".into(),
            ));
        }
        if exercise != "arc_swipe" {
            return Err(DecodeError::Invalid(format!(
                "unknown exercise `{exercise}`; only `arc_swipe`"
            )));
        }
    }
    if let ClientMsg::Setpoints {
        engine_speed: Some(rpm),
        ..
    } = &msg
    {
        if !(0.0..=MAX_ENGINE_SPEED_RPM).contains(rpm) {
            return Err(DecodeError::Invalid(format!(
                "engine_speed {rpm} rpm is outside 0 … {MAX_ENGINE_SPEED_RPM}"
            )));
        }
    }
    Ok(msg)
}

#[cfg(test)]
#[path = "protocol_tests.rs"]
mod tests;
