//! A trained policy driving a live session: the same observation, goal rule
//! and control period as in training, fed from the protocol's `state`
//! frames (`excaval drive --policy`) or, in a session the server pilots
//! (`hello.pilot`), from the simulator's output on the tick thread
//! (`live::autopilot`).

use super::checkpoint::{Policy, PolicyFile};
use super::excavator::ExcavatorConfig;
use super::observe::{observation, tracked_points, GoalTracker, ObsInput};
use super::PpoError;
use crate::sim::{BodyPose, Course, JointState, Setpoints};

/// The policy and where its episode stands.
#[derive(Debug, Clone)]
pub struct PolicyPilot {
    policy: Policy,
    config: ExcavatorConfig,
    course: Course,
    goals: GoalTracker,
    /// Tracked points and time at the last action.
    last: Option<([[f64; 3]; 3], f64)>,
    actions: usize,
    running: bool,
}

impl PolicyPilot {
    /// Whether `file` can pilot a session: its environment settings parse
    /// and validate, and its shapes fit them (the observation width of its
    /// `observation`, four actions). Returns those settings.
    pub fn check(file: &PolicyFile) -> Result<ExcavatorConfig, PpoError> {
        let config = file.env_config()?;
        if config.goal_rule != super::observe::GoalRule::Ball {
            // A `state` frame does not say which gate is next; following
            // the session's gates would need its exercise events.
            return Err(PpoError::Config(format!(
                "the policy was trained with the `{}` goal rule; a pilot follows the `ball` rule only",
                config.goal_rule.name()
            )));
        }
        let policy = file.policy()?;
        let width = observation(
            config.observation,
            &ObsInput {
                bodies: &[],
                joints: &[JointState::default(); 4],
                tip: [0.0; 3],
                prev: [[0.0; 3]; 3],
                dt: 1.0,
                goal: [0.0; 3],
            },
        )
        .len();
        if policy.obs_dim() != width || file.act_dim != 4 {
            return Err(PpoError::Config(format!(
                "the policy takes {} observations and gives {} actions; a `{}` observation is {width} wide and the excavator has 4 functions",
                policy.obs_dim(),
                file.act_dim,
                config.observation.name()
            )));
        }
        Ok(config)
    }

    /// A pilot for a session on `course` ([`PolicyPilot::check`] first).
    pub fn new(file: &PolicyFile, course: Course) -> Result<Self, PpoError> {
        let config = Self::check(file)?;
        Ok(Self {
            policy: file.policy()?,
            config,
            course,
            goals: GoalTracker::default(),
            last: None,
            actions: 0,
            running: false,
        })
    }

    /// The environment settings the policy was trained in.
    pub fn config(&self) -> &ExcavatorConfig {
        &self.config
    }

    /// Goals reached.
    pub fn goals(&self) -> usize {
        self.goals.reached
    }

    /// Actions taken.
    pub fn actions(&self) -> usize {
        self.actions
    }

    /// Every goal reached, or the episode's step limit used up.
    pub fn finished(&self) -> bool {
        self.goals.done(&self.course) || self.actions >= self.config.max_steps
    }

    /// One `state` frame (and the engine speed of the latest `score`
    /// frame, rpm): the setpoints to send when an action is due. Until the
    /// engine runs at the policy's setting it holds the sticks still with
    /// the dial turned, as training's warm-up does.
    pub fn on_state(
        &mut self,
        time: f64,
        joints: &[JointState; 4],
        tip: [f64; 3],
        bodies: &[BodyPose],
        engine_rpm: f64,
    ) -> Option<Setpoints> {
        let setting = self.config.engine_speed;
        if !self.running {
            if engine_rpm >= 0.98 * setting && time >= 1.0 {
                self.running = true;
            } else {
                return Some(Setpoints::new([0.0; 4]).with_engine_speed(setting));
            }
        }
        let period = self.config.control_every as f64 * crate::sim::SimConfig::default().dt;
        let now = tracked_points(bodies, tip);
        let Some((prev, at)) = self.last else {
            self.last = Some((now, time));
            return None;
        };
        if time + 1e-9 < at + period || self.finished() {
            return None;
        }
        self.goals
            .update(&self.course, &tip, self.config.goal_radius);
        let obs = observation(
            self.config.observation,
            &ObsInput {
                bodies,
                joints,
                tip,
                prev,
                dt: time - at,
                goal: self.goals.goal(&self.course),
            },
        );
        self.last = Some((now, time));
        self.actions += 1;
        Some(Setpoints::new(self.policy_action(&obs)))
    }

    fn policy_action(&self, obs: &[f64]) -> [f64; 4] {
        let a = self.policy.act(obs);
        std::array::from_fn(|k| a.get(k).copied().unwrap_or(0.0))
    }
}
