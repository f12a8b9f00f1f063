//! excaval: an open real-time operator-training score server for hydraulic
//! excavators. The library holds every part; the `excaval` binary only
//! parses its command line and calls them (`src/cli/`).
//!
//! From the inside out (each layer uses only the ones above it):
//!
//! - [`sim`]: the authoritative simulator (rapier3d): the machine, its
//!   hydraulics and engine, the Arc Swipe exercise, its metrics and
//!   infractions, and the arm's kinematics. Knows no clock and no I/O.
//! - [`rubric`]: the Vortex Arc Swipe scoring rules, loaded from data, and
//!   the expert rule.
//! - [`stats`]: ranks, Spearman ρ, AUROC, percentiles.
//! - [`identity`]: the one id rule, random tokens, trainee credentials.
//! - [`operators`]: scripted operators with skill profiles, a headless
//!   session run to its end, and synthetic populations run in parallel.
//! - [`vortex`]: Vortex session files (wide and long layouts).
//! - [`fidelity`]: the fidelity report: per-session features of real and
//!   synthetic sessions side by side, relations as fitted lines, Markdown
//!   and SVG plots.
//! - [`score`]: the learned scorer (ONNX VAEs run with `ort`): the runtime
//!   loader, resampling, features, streaming and batch scoring, evaluation.
//! - [`storage`]: SQLite: session records, the batching writer, reads.
//! - [`live`]: the tick driver: one simulation per trainee on tick threads
//!   off the async runtime, thread priorities.
//! - [`api`]: HTTP and WebSocket: `app(state) -> Router`, the protocol,
//!   admission, connection limits, REST reports and enrolment.
//! - [`ppo`]: offline PPO: policies trained in the simulator with the
//!   learned score as reward, evaluated, exported, driving live sessions.
//! - [`server`]: starting and stopping the whole server.
//! - [`scripted_clients`]: scripted trainees driving a live server over the
//!   real protocol (`excaval drive`, the load benchmark).

pub mod api;
mod choices;
pub mod fidelity;
pub mod identity;
pub mod live;
pub mod operators;
pub mod ppo;
pub mod rubric;
pub mod score;
pub mod scripted_clients;
pub mod server;
pub mod sim;
pub mod stats;
pub mod storage;
mod svg;
pub mod vortex;

pub use rubric::Rubric;
pub use sim::{Setpoints, Sim, SimConfig, StepOutput};
