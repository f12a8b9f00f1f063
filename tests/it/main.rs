//! excaval's integration tests: one binary, one module per area.

mod architecture;
mod cli;
mod common;
mod config;
mod determinism;
mod engine;
mod facts;
mod fidelity;
mod imported;
mod infractions;
mod kinematics;
mod learned;
mod limits;
mod onnx;
mod operators;
mod population;
mod ppo;
mod ppo_onnx;
mod process;
mod rest;
mod rubric;
mod scorer;
mod security;
mod server;
mod vortex;
mod ws;
