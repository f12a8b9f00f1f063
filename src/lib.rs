//! excaval: an open real-time operator-training score server for hydraulic
//! excavators.
//!
//! - [`sim`]: the authoritative simulator (rapier3d) with the Arc Swipe
//!   exercise, its metrics and infractions;
//! - [`rubric`]: the Vortex Arc Swipe scoring rules, loaded from data;
//! - [`identity`]: the one id rule, random tokens, trainee credentials;
//! - [`kinematics`]: forward and inverse kinematics of the arm;
//! - [`operators`]: scripted reference operators;
//! - [`session`]: running a headless session to its end;
//! - [`population`]: a population of synthetic operators run in parallel;
//! - [`onnx`]: finding and loading ONNX Runtime;
//! - [`vortex`]: Vortex session files (wide and long layouts);
//! - [`resample`]: bringing sessions to a common sample rate;
//! - [`score`]: the learned scorer (ONNX VAEs run with `ort`);
//! - [`priority`]: thread niceness, so session ticks win the CPU over I/O.

pub mod identity;
pub mod kinematics;
pub mod onnx;
pub mod operators;
pub mod population;
pub mod priority;
pub mod progress;
pub mod resample;
pub mod rubric;
pub mod score;
pub mod session;
pub mod sim;
pub mod stats;

pub use rubric::Rubric;
pub use sim::{Setpoints, Sim, SimConfig, StepOutput};
pub mod api;
pub mod drive;
pub mod live;
pub mod protocol;
pub mod server;
pub mod storage;
pub mod vortex;
