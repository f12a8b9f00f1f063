//! The excavator task as a PPO environment, over the authoritative [`Sim`]
//! and the live server's streaming scorer ([`ScoreStream`]).
//!
//! - One action holds the four setpoints for [`ExcavatorConfig::control_every`]
//!   physics steps (6 × 1/60 s: 10 Hz, the recording rate); the dial is set
//!   once per run ([`ExcavatorConfig::engine_speed`]).
//! - The paper's task as its code has it: the goals are the gates' centres
//!   in passing order; a goal is reached within `goal_radius` of the bucket
//!   teeth and the next becomes the target; the episode terminates after the
//!   last goal (or when the session itself ends) and is truncated at
//!   `max_steps`.
//! - Rewards: R_G = 1 − ‖G − B‖/`goal_scale`; R_D and R_S from the scorer,
//!   held between its points (it scores at 1 Hz); reset runs the machine
//!   with the sticks at rest until the engine is at its setting and the
//!   scorer has given its first point, so every step has all three.

use serde::{Deserialize, Serialize};

use super::env::{Env, Transition};
pub use super::observe::GoalRule;
pub use super::observe::ObsKind;
use super::observe::{dist, gate_centre, observation, tracked_points, GoalTracker, ObsInput};
use super::PpoError;
use crate::score::{ScoreStream, Scorer};
use crate::sim::{Setpoints, Sim, SimConfig, Snapshot};

/// Which reward parts the policy learns from (the paper's Table 5 columns).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RewardMode {
    /// R_G alone.
    Task,
    /// R_G + R_D.
    Dynamic,
    /// R_G + R_S.
    Safety,
    /// R_G + R_D + R_S.
    #[serde(rename = "dynamic+safety")]
    DynamicSafety,
}

crate::choices::named_choices!(RewardMode {
    Task => "task",
    Dynamic => "dynamic",
    Safety => "safety",
    DynamicSafety => "dynamic+safety",
});

impl RewardMode {
    /// Whether the mode needs the learned scorer.
    pub fn needs_scorer(self) -> bool {
        self != RewardMode::Task
    }
}

/// What R_D and R_S are made of.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LearnedReward {
    /// The paper's 1 − KL to the expert reference.
    Kl,
    /// The calibrated display scores ÷ 100 (0–1): what the trainee sees.
    Display,
    /// The display calibration continued beyond its 0 mark on a log scale
    /// of the measure m: 1 − ln(max(m, m₁₀₀)/m₁₀₀) / ln(m₀/m₁₀₀) — 1 at the
    /// 100 mark, 0 at the 0 mark as the display, then negative without a
    /// floor, so a policy far from the experts still sees which way is
    /// better (the display is flat at 0 there).
    Dense,
}

crate::choices::named_choices!(LearnedReward { Kl => "kl", Display => "display", Dense => "dense" });

/// [`LearnedReward::Dense`] of measure `m` under `c`.
pub fn dense_reward(c: &crate::score::manifest::Calibration, m: f64) -> f64 {
    let (full, zero) = (
        c.kl_full.max(1e-12),
        c.kl_zero.max(c.kl_full * (1.0 + 1e-9)),
    );
    let span = (zero / full).ln().max(1e-12);
    1.0 - (m.max(full) / full).ln() / span
}

/// The environment's settings; recorded in every policy file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ExcavatorConfig {
    /// Reward parts learned from.
    pub reward: RewardMode,
    /// Weights of R_G, R_D, R_S (parts outside the mode weigh 0).
    pub weights: [f64; 3],
    /// Observation vector.
    pub observation: ObsKind,
    /// Form of the learned parts.
    pub learned: LearnedReward,
    /// Physics steps per action.
    pub control_every: u64,
    /// Actions per episode before it is truncated.
    pub max_steps: usize,
    /// The engine-speed dial, rpm (snapped to a detent).
    pub engine_speed: f64,
    /// Course layout seed; the same course every episode, as the paper's
    /// fixed goal.
    pub course_seed: u64,
    /// When a goal counts as reached.
    pub goal_rule: GoalRule,
    /// A goal is reached within this distance of the teeth, m (the
    /// `ball` rule).
    pub goal_radius: f64,
    /// R_G's distance scale, m (the paper's 10).
    pub goal_scale: f64,
    /// Added to R_G on the step a goal is reached (0: the paper's R_G).
    /// The paper's R_G alone pays for standing near a goal: each goal
    /// reached moves the target further off, so R_G drops (docs/PPO.md).
    pub goal_bonus: f64,
    /// On completing the course, credit R_G for every step left to
    /// `max_steps` as if the teeth rested on the last goal (R_G = 1 each):
    /// finishing early then pays at least what standing still would have
    /// (false: the paper's, where completing ends the stream of positive
    /// rewards and so costs return).
    pub completion_credit: bool,
}

impl Default for ExcavatorConfig {
    fn default() -> Self {
        Self {
            reward: RewardMode::Task,
            weights: [1.0; 3],
            observation: ObsKind::Paper,
            learned: LearnedReward::Dense,
            control_every: crate::sim::RECORD_EVERY,
            max_steps: 1_200,
            engine_speed: 1_800.0,
            course_seed: 1,
            goal_rule: GoalRule::Ball,
            goal_radius: 1.0,
            goal_scale: 10.0,
            goal_bonus: 0.0,
            completion_credit: false,
        }
    }
}

impl ExcavatorConfig {
    /// Check every field's domain.
    pub fn validate(&self) -> Result<(), PpoError> {
        let bad = |what: &str| Err(PpoError::Config(what.to_string()));
        if self.weights.iter().any(|w| !w.is_finite()) {
            return bad("reward weights must be finite");
        }
        if !(1..=600).contains(&self.control_every) {
            return bad("control_every must be 1…600 physics steps");
        }
        if self.max_steps == 0 {
            return bad("max_steps must be at least 1");
        }
        if !(self.goal_radius > 0.0 && self.goal_scale > 0.0) {
            return bad("goal_radius and goal_scale must be positive");
        }
        if !(self.goal_bonus.is_finite() && (0.0..=1e4).contains(&self.goal_bonus)) {
            return bad("goal_bonus must be in [0, 10000]");
        }
        if !(self.engine_speed.is_finite() && self.engine_speed > 0.0) {
            return bad("engine_speed must be a positive rpm");
        }
        Ok(())
    }

    /// R_G of one action: `d` the teeth's distance to the goal, m (before a
    /// reached goal moves on), `reached` goals reached by this action, and
    /// `completed_at` the action count when it completed the course.
    pub fn goal_reward(&self, d: f64, reached: usize, completed_at: Option<usize>) -> f64 {
        let mut r = 1.0 - d / self.goal_scale + self.goal_bonus * reached as f64;
        if let (Some(steps), true) = (completed_at, self.completion_credit) {
            r += self.max_steps.saturating_sub(steps) as f64;
        }
        r
    }

    /// The weights the mode leaves on (R_G always).
    pub fn effective_weights(&self) -> [f64; 3] {
        let [t, d, s] = self.weights;
        match self.reward {
            RewardMode::Task => [t, 0.0, 0.0],
            RewardMode::Dynamic => [t, d, 0.0],
            RewardMode::Safety => [t, 0.0, s],
            RewardMode::DynamicSafety => [t, d, s],
        }
    }
}

/// An episode's figures (the columns of the paper's Table 5 and more).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct EpisodeReport {
    /// Actions taken.
    pub steps: usize,
    /// Simulated time since the episode's first action, s.
    pub time: f64,
    /// Goals reached.
    pub goals: usize,
    /// Goals on the course.
    pub goals_total: usize,
    /// The session's own gates passed (`Exercise Number of goals met` less
    /// the start, which Vortex counts as goal 1).
    pub gates_passed: f64,
    /// Session averages at the end, %: torque, power, fuel rate.
    pub torque_avg: f64,
    /// See `torque_avg`.
    pub power_avg: f64,
    /// See `torque_avg`.
    pub fuel_avg: f64,
    /// Infraction counters at the end, in [`crate::sim::metrics::INFRACTION_COUNTERS`] order.
    pub infractions: [f64; 6],
    /// Sum of the five infraction counters (arc restarts left out).
    pub infractions_total: f64,
    /// The rubric's score at the end (0 best … −100).
    pub rubric: f64,
    /// Mean learned display scores over the episode's scorer points.
    pub dynamic_score: Option<f64>,
    /// See `dynamic_score`.
    pub safety_score: Option<f64>,
    /// Sum of each reward part.
    pub returns: [f64; 3],
}

/// The excavator environment.
pub struct ExcavatorEnv {
    config: ExcavatorConfig,
    /// After the warm-up: where every episode starts.
    start: Option<(Snapshot, Option<ScoreStream>, [f64; 2])>,
    sim: Sim,
    stream: Option<ScoreStream>,
    scorer: Option<Scorer>,
    goals: GoalTracker,
    steps: usize,
    learned: [f64; 2],
    prev: [[f64; 3]; 3],
    t0: f64,
    scores: (f64, f64, usize),
    returns: [f64; 3],
}

impl ExcavatorEnv {
    /// A new environment; `scorer` is needed for the learned modes and,
    /// when given, logs R_D and R_S in every mode.
    pub fn new(config: ExcavatorConfig, scorer: Option<Scorer>) -> Result<Self, PpoError> {
        config.validate()?;
        if config.reward.needs_scorer() && scorer.is_none() {
            return Err(PpoError::Config(format!(
                "reward `{}` needs the learned scorer's models",
                config.reward.name()
            )));
        }
        let sim = Sim::new(SimConfig::default(), config.course_seed)
            .map_err(|e| PpoError::Env(e.to_string()))?;
        Ok(Self {
            config,
            start: None,
            sim,
            stream: None,
            scorer,
            goals: GoalTracker::default(),
            steps: 0,
            learned: [0.0; 2],
            prev: [[0.0; 3]; 3],
            t0: 0.0,
            scores: (0.0, 0.0, 0),
            returns: [0.0; 3],
        })
    }

    /// The settings.
    pub fn config(&self) -> &ExcavatorConfig {
        &self.config
    }

    /// The simulator (read only).
    pub fn sim(&self) -> &Sim {
        &self.sim
    }

    /// Push the latest sample to the scorer; hold its last point.
    fn score(&mut self) -> Result<(), PpoError> {
        let Some(stream) = self.stream.as_mut() else {
            return Ok(());
        };
        let o = self.sim.output();
        let points = stream
            .push_all(o.time, &o.metrics)
            .map_err(|e| PpoError::Env(format!("learned scorer: {e}")))?;
        for p in &points {
            self.scores.0 += p.dynamic;
            self.scores.1 += p.safety;
            self.scores.2 += 1;
        }
        if let Some(p) = points.last() {
            self.learned = match self.config.learned {
                LearnedReward::Kl => [p.r_dynamic, p.r_safety],
                LearnedReward::Display => [p.dynamic / 100.0, p.safety / 100.0],
                LearnedReward::Dense => {
                    let m = stream.scorer().manifest();
                    [
                        dense_reward(
                            &m.dynamics.calibration,
                            p.error_dynamic.unwrap_or(p.kl_dynamic),
                        ),
                        dense_reward(&m.safety.calibration, p.kl_safety),
                    ]
                }
            };
        }
        Ok(())
    }

    /// Advance one action's worth of physics steps.
    fn advance(&mut self, sp: &Setpoints) -> Result<(), PpoError> {
        for _ in 0..self.config.control_every {
            if self.sim.output().done {
                break;
            }
            self.sim.step(sp);
        }
        self.score()
    }

    /// Run with the sticks at rest until the engine is at its setting and
    /// the scorer (if any) has a point; at most 60 s.
    fn warm_up(&mut self) -> Result<(), PpoError> {
        self.stream = match &self.scorer {
            Some(s) => Some(s.stream().map_err(|e| PpoError::Env(e.to_string()))?),
            None => None,
        };
        let dial = Setpoints::new([0.0; 4]).with_engine_speed(self.config.engine_speed);
        self.advance(&dial)?;
        let setting = self.sim.output().metrics.engine_speed_setting;
        let still = Setpoints::new([0.0; 4]);
        let mut has_point = self.stream.is_none();
        while self.sim.output().time < 60.0 {
            let m = &self.sim.output().metrics;
            if m.engine_rpm >= 0.98 * setting && has_point {
                return Ok(());
            }
            self.advance(&still)?;
            has_point = has_point || self.scores.2 > 0;
        }
        Err(PpoError::Env(
            "the engine did not reach its setting within 60 s".into(),
        ))
    }

    fn observation(&self) -> Vec<f64> {
        let o = self.sim.output();
        observation(
            self.config.observation,
            &ObsInput {
                bodies: &o.bodies,
                joints: &o.joints,
                tip: o.tip,
                prev: self.prev,
                dt: self.config.control_every as f64 * self.sim.config().dt,
                goal: self.goal(),
            },
        )
    }

    /// The current goal, world, m.
    fn goal(&self) -> [f64; 3] {
        let course = self.sim.course();
        match self.config.goal_rule {
            GoalRule::Ball => self.goals.goal(course),
            GoalRule::Gates => gate_centre(
                course,
                self.sim
                    .next_gate()
                    .min(course.gates.len().saturating_sub(1)),
            ),
        }
    }

    /// Gates the session has passed (`Exercise Number of goals met` less
    /// the start; the warm-up, sticks at rest, passes none).
    fn gates_passed(&self) -> usize {
        let met = self.sim.output().metrics.goals_met;
        (met - crate::sim::course::START_GOALS as f64).max(0.0) as usize
    }

    fn points(&self) -> [[f64; 3]; 3] {
        let o = self.sim.output();
        tracked_points(&o.bodies, o.tip)
    }

    /// The episode so far.
    pub fn report(&self) -> EpisodeReport {
        let o = self.sim.output();
        let m = &o.metrics;
        let infractions = [
            m.poles_touched,
            m.poles_fell,
            m.balls_knocked,
            m.equipment_collisions,
            m.environment_collisions,
            m.arc_restarts,
        ];
        let (d, s, n) = self.scores;
        let mean = |x: f64| (n > 0).then(|| x / n as f64);
        EpisodeReport {
            steps: self.steps,
            time: o.time - self.t0,
            goals: match self.config.goal_rule {
                GoalRule::Ball => self.goals.reached,
                GoalRule::Gates => self.gates_passed(),
            },
            goals_total: self.sim.course().gates.len(),
            gates_passed: self.gates_passed() as f64,
            torque_avg: m.engine_torque_average,
            power_avg: m.engine_average_power,
            fuel_avg: m.fuel_rate_average,
            infractions,
            infractions_total: infractions[..5].iter().sum(),
            rubric: m.score,
            dynamic_score: mean(d),
            safety_score: mean(s),
            returns: self.returns,
        }
    }
}

impl Env for ExcavatorEnv {
    fn obs_dim(&self) -> usize {
        match self.config.observation {
            ObsKind::Paper => 19,
            ObsKind::Goal => 22,
        }
    }

    fn act_dim(&self) -> usize {
        4
    }

    fn reward_parts(&self) -> Vec<&'static str> {
        vec!["task", "dynamic", "safety"]
    }

    fn reset(&mut self, _seed: u64) -> Result<Vec<f64>, PpoError> {
        // The course and the warm-up are the same every episode: warm up
        // once, then start each episode from a snapshot.
        match &self.start {
            Some((snap, stream, learned)) => {
                self.sim.restore(snap);
                self.stream = stream.clone();
                self.learned = *learned;
            }
            None => {
                self.sim
                    .reset(self.config.course_seed)
                    .map_err(|e| PpoError::Env(e.to_string()))?;
                self.scores = (0.0, 0.0, 0);
                self.warm_up()?;
                self.start = Some((self.sim.snapshot(), self.stream.clone(), self.learned));
            }
        }
        self.goals = GoalTracker::default();
        self.steps = 0;
        self.scores = (0.0, 0.0, 0);
        self.returns = [0.0; 3];
        self.t0 = self.sim.output().time;
        self.prev = self.points();
        Ok(self.observation())
    }

    fn step(&mut self, action: &[f64]) -> Result<Transition, PpoError> {
        let mut a = [0.0; 4];
        for (k, x) in a.iter_mut().enumerate() {
            let v = action.get(k).copied().unwrap_or(0.0);
            *x = if v.is_finite() {
                v.clamp(-1.0, 1.0)
            } else {
                0.0
            };
        }
        self.prev = self.points();
        let (goal_before, gates_before) = (self.goal(), self.gates_passed());
        self.advance(&Setpoints::new(a))?;
        self.steps += 1;
        let tip = self.sim.output().tip;
        let (d, reached, completed) = match self.config.goal_rule {
            GoalRule::Ball => {
                let before = self.goals.reached;
                let d = self
                    .goals
                    .update(self.sim.course(), &tip, self.config.goal_radius);
                let done = self.goals.done(self.sim.course());
                (d, self.goals.reached - before, done)
            }
            GoalRule::Gates => {
                // R_G's distance to the gate aimed at before this action
                // (as `ball` measures before a reached goal moves on).
                let d = dist(&goal_before, &tip);
                let reached = self.gates_passed().saturating_sub(gates_before);
                (
                    d,
                    reached,
                    self.sim.next_gate() >= self.sim.course().gates.len(),
                )
            }
        };
        let r_goal = self
            .config
            .goal_reward(d, reached, completed.then_some(self.steps));
        let parts = vec![r_goal, self.learned[0], self.learned[1]];
        let w = self.config.effective_weights();
        let reward = parts.iter().zip(w).map(|(p, w)| p * w).sum();
        for (r, p) in self.returns.iter_mut().zip(&parts) {
            *r += p;
        }
        let terminated = completed || self.sim.output().done;
        Ok(Transition {
            obs: self.observation(),
            reward,
            parts,
            terminated,
            truncated: !terminated && self.steps >= self.config.max_steps,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_goal_bonus_and_the_completion_credit_are_off_by_default_and_pay_as_documented() {
        let close = |a: f64, b: f64| assert!((a - b).abs() < 1e-12, "{a} vs {b}");
        // The paper's R_G.
        let paper = ExcavatorConfig::default();
        close(paper.goal_reward(2.0, 0, None), 0.8);
        close(paper.goal_reward(0.5, 1, Some(300)), 0.95);
        let shaped = ExcavatorConfig {
            goal_bonus: 5.0,
            completion_credit: true,
            max_steps: 1_000,
            ..ExcavatorConfig::default()
        };
        close(shaped.goal_reward(2.0, 0, None), 0.8);
        close(shaped.goal_reward(0.5, 1, None), 5.95);
        // Completing at action 300 of 1,000: 700 steps at R_G = 1.
        close(shaped.goal_reward(0.5, 1, Some(300)), 705.95);
        close(shaped.goal_reward(0.5, 1, Some(1_200)), 5.95);
        let bad = ExcavatorConfig {
            goal_bonus: f64::NAN,
            ..ExcavatorConfig::default()
        };
        assert!(bad.validate().is_err());
    }

    #[test]
    fn the_dense_reward_meets_the_display_at_its_marks_and_goes_on_below() {
        let c = crate::score::manifest::Calibration {
            kl_full: 0.02,
            kl_zero: 0.04,
        };
        assert!((dense_reward(&c, 0.01) - 1.0).abs() < 1e-12);
        assert!((dense_reward(&c, 0.02) - 1.0).abs() < 1e-12);
        assert!(dense_reward(&c, 0.04).abs() < 1e-12);
        // Twice the 0 mark is as far below 0 as the band is wide.
        assert!((dense_reward(&c, 0.08) + 1.0).abs() < 1e-12);
    }
}
