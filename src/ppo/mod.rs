//! Offline PPO: policies trained in the simulator with the learned score as
//! reward (the paper's §4–5 validation of its score).
//!
//! - [`mlp`], [`elu`], [`matmul`], [`policy`], [`adam`]: the actor-critic on nalgebra with
//!   hand-derived gradients and PyTorch's Adam (docs/PPO.md says why not a
//!   tensor library);
//! - [`normalize`]: observation and reward statistics, saved with a policy;
//! - [`env`](mod@env): the environment interface, a parallel vector of
//!   them, the toy task;
//! - [`excavator`]: the excavator task over `Sim` and the live
//!   `ScoreStream`, with its [`settings`]; [`pilot`]: the same policy fed from `state` frames;
//! - [`train`]: the PPO loop, [`hyper`] its hyperparameters, [`anchor`] a KL
//!   penalty to a warm start's source, [`rollout`] its rollouts; [`run`](mod@run): a run's folder (log,
//!   checkpoints, policy files); [`checkpoint`], [`onnx`]: the policy file
//!   and its ONNX export; [`eval`], [`table5`]: evaluating policies and the
//!   paper's Table 5; [`procedure`]: the committed policy's procedure;
//!   [`clone`](mod@clone): a policy cloned from a scripted operator, a
//!   warm start's source.

pub mod adam;
pub mod anchor;
pub mod checkpoint;
pub mod clone;
pub mod elu;
pub mod env;
pub mod eval;
pub mod excavator;
pub mod ghost;
pub mod guided;
pub mod hyper;
pub mod matmul;
pub mod mlp;
pub mod normalize;
pub mod observe;
pub mod onnx;
pub mod pilot;
pub mod policy;
pub mod procedure;
pub mod rollout;
pub mod run;
pub mod settings;
pub mod table5;
pub mod train;

pub use checkpoint::{Policy, PolicyFile};
pub use env::{Env, PointReach, Transition, VecEnv};
pub use run::{run, TrainConfig};
pub use train::{Hyper, Learner, UpdateLog};

/// Errors of training and running policies.
#[derive(Debug, thiserror::Error)]
pub enum PpoError {
    /// A setting is out of range or inconsistent.
    #[error("invalid PPO configuration: {0}")]
    Config(String),
    /// An environment failed.
    #[error("environment: {0}")]
    Env(String),
}
