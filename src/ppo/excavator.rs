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
//! - Starts along the course (`start_along`, off by default): a share of the
//!   training episodes begins at a moment of the scripted expert's drive of
//!   the same course instead of at its beginning, so the parts of the
//!   course a policy reaches late (the lift to the next arc) are met early
//!   and often; evaluation always starts at the beginning.

use std::sync::Arc;

use serde::Serialize;

use super::env::{Env, Transition};
use super::ghost::Ghost;
pub use super::observe::GoalRule;
pub use super::observe::ObsKind;
use super::observe::{dist, gates_goal, observation, tracked_points, GoalTracker, ObsInput};
pub use super::settings::{
    dense_dynamic, dense_reward, ExcavatorConfig, LearnedReward, RewardMode, START_SPACING,
};
use super::PpoError;
use crate::operators::Observation;
use crate::operators::Style;
use crate::score::{ScoreStream, Scorer};
use crate::sim::{Setpoints, Sim, SimConfig, Snapshot};

/// An episode's figures (the columns of the paper's Table 5 and more).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct EpisodeReport {
    /// Actions taken.
    pub steps: usize,
    /// Simulated time since the episode's first action, s.
    pub time: f64,
    /// Goals reached (the `gates` rule: the gates passed, and the set-down
    /// as one more on a course with a finish).
    pub goals: usize,
    /// Goals on the course (the `gates` rule: its gates, and its finish).
    pub goals_total: usize,
    /// The session's own gates passed (`Exercise Number of goals met` less
    /// the start, which Vortex counts as goal 1).
    pub gates_passed: f64,
    /// Session averages at the end: torque, % of the maximum.
    pub torque_avg: f64,
    /// Power, % of the maximum.
    pub power_avg: f64,
    /// Fuel rate, L/h over the session (Vortex's `Fuel Consumption Rate
    /// Average`; the paper's Table 5 labels it %).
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
    /// The weighted reward of each action, in order (what the learner
    /// sees; not serialised), recorded by [`super::eval::episodes`] (the
    /// environment keeps none: its step is training's hot path):
    /// [`EpisodeReport::discounted_return`].
    #[serde(skip)]
    pub rewards: Vec<f64>,
}

impl EpisodeReport {
    /// Σₖ γᵏ rₖ over the episode's weighted rewards: the value the learner
    /// maximises from the episode's start (PPO's γ), where `returns` is
    /// what an evaluation counts (γ = 1 over the parts).
    pub fn discounted_return(&self, gamma: f64) -> f64 {
        self.rewards
            .iter()
            .rev()
            .fold(0.0, |acc, r| r + gamma * acc)
    }
}

/// A state an episode can start from: the simulator, the scorer's stream
/// and its held reward parts, and the goals the ball rule counts reached.
#[derive(Clone)]
struct Start {
    sim: Snapshot,
    stream: Option<ScoreStream>,
    learned: [f64; 2],
    goals_reached: usize,
    /// The pacing guide at this moment (`ghost` observation).
    ghost: Option<Ghost>,
}

/// The excavator environment.
pub struct ExcavatorEnv {
    config: ExcavatorConfig,
    /// Built at the first reset (or shared by [`ExcavatorEnv::share_starts`]):
    /// the course's beginning after the warm-up (first), then the starts
    /// along the course (when `start_along` > 0). The same for every
    /// environment of a run, so they share one copy.
    starts: Arc<[Start]>,
    sim: Sim,
    stream: Option<ScoreStream>,
    scorer: Option<Scorer>,
    goals: GoalTracker,
    /// The `ghost` observation's pacing guide, acting on every
    /// observation ([`Ghost`]).
    ghost: Option<Ghost>,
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
            starts: Arc::from([]),
            sim,
            stream: None,
            scorer,
            goals: GoalTracker::default(),
            ghost: None,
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

    /// Simulated time one action holds, s (`control_every` physics steps).
    pub fn action_period(&self) -> f64 {
        self.config.control_every as f64 * self.sim.config().dt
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
                    let scorer = stream.scorer();
                    [
                        dense_dynamic(scorer, p),
                        dense_reward(&scorer.manifest().safety.calibration, p.kl_safety),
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

    /// The state to keep as a start.
    fn start_here(&self, goals_reached: usize, ghost: Option<Ghost>) -> Start {
        Start {
            sim: self.sim.snapshot(),
            stream: self.stream.clone(),
            learned: self.learned,
            goals_reached,
            ghost,
        }
    }

    /// A scripted operator of `style` for this run's course at this run's
    /// dial, which the run holds ([`ScriptedOperator::at_engine_speed`]):
    /// the baseline `ppo eval --operator` drives and the operator a clone
    /// learns from.
    ///
    /// [`ScriptedOperator::at_engine_speed`]: crate::operators::ScriptedOperator::at_engine_speed
    pub fn scripted_operator(&self, style: Style) -> crate::operators::ScriptedOperator {
        let dial = self.sim.output().metrics.engine_speed_setting;
        crate::operators::ScriptedOperator::at_engine_speed(style, self.sim.course(), dial)
    }

    /// The scripted expert at this run's dial ([`super::ghost::expert`]).
    fn expert(&self) -> crate::operators::ScriptedOperator {
        self.scripted_operator(Style::Smooth)
    }

    /// Let the pacing guide act on the current state (`ghost` only).
    fn move_ghost(&mut self) {
        let period = self.action_period();
        if let Some(ghost) = self.ghost.as_mut() {
            ghost.act(&Observation::of(&self.sim), period);
        }
    }

    /// What the pacing guide's operator would do now, clipped to [−1, 1]
    /// (`ghost` observation only): the label a clone of it learns.
    pub fn ghost_action(&self) -> Option<[f64; 4]> {
        self.ghost.as_ref().map(Ghost::action)
    }

    /// A clone's whole label (`ghost` observation only): the guide's
    /// setpoints, and with `guide_pace` a fifth action of 0 — the expert's
    /// own pace.
    pub fn ghost_label(&self) -> Option<Vec<f64>> {
        self.ghost_action().map(|a| {
            let mut label = a.to_vec();
            if self.config.guide_pace {
                label.push(0.0);
            }
            label
        })
    }

    /// From the warm-up on, let the scripted expert (`smooth` at this run's
    /// dial) drive the course, stepping the scorer as an episode does, and
    /// keep a start every [`START_SPACING`] s until it has completed the
    /// exercise (the last gate; on a course with a finish, the set-down),
    /// or the session ends, or it gives up.
    fn expert_starts(&mut self) -> Result<Vec<Start>, PpoError> {
        let mut expert = self.expert();
        let mut goals = GoalTracker::default();
        let mut starts = Vec::new();
        let mut next = self.sim.output().time + START_SPACING;
        let mut steps = 0;
        while !self.sim.output().done && !self.sim.exercise_complete() && !expert.gave_up() {
            let sp = expert.act_in(&self.sim);
            self.sim.step(&sp);
            steps += 1;
            if steps % self.config.control_every != 0 {
                continue;
            }
            self.score()?;
            goals.update(
                self.sim.course(),
                &self.sim.output().tip,
                self.config.goal_radius,
            );
            if self.sim.output().time >= next {
                let ghost =
                    (self.config.observation == ObsKind::Ghost).then(|| Ghost::new(expert.clone()));
                starts.push(self.start_here(goals.reached, ghost));
                next += START_SPACING;
            }
        }
        Ok(starts)
    }

    /// Build the starts if this environment has none yet: warm up once
    /// (and drive the expert once); every episode then begins from a
    /// snapshot, since the course and the warm-up are the same each time.
    fn prepare_starts(&mut self) -> Result<(), PpoError> {
        if !self.starts.is_empty() {
            return Ok(());
        }
        self.sim
            .reset(self.config.course_seed)
            .map_err(|e| PpoError::Env(e.to_string()))?;
        self.scores = (0.0, 0.0, 0);
        self.warm_up()?;
        let ghost = (self.config.observation == ObsKind::Ghost).then(|| Ghost::new(self.expert()));
        let mut starts = vec![self.start_here(0, ghost)];
        if self.config.start_along > 0.0 {
            starts.extend(self.expert_starts()?);
        }
        self.starts = starts.into();
        Ok(())
    }

    /// Give `others` this one's starts, building them first if needed: a
    /// run's N environments then warm up and drive the expert once, not N
    /// times, and hold one copy. Only environments of the same settings and
    /// the same [`Scorer`] take them; any other keeps building its own.
    pub fn share_starts<'a>(
        &mut self,
        others: impl IntoIterator<Item = &'a mut ExcavatorEnv>,
    ) -> Result<(), PpoError> {
        self.prepare_starts()?;
        for other in others {
            let same_scorer = match (&self.scorer, &other.scorer) {
                (None, None) => true,
                (Some(a), Some(b)) => a.same(b),
                _ => false,
            };
            // A start holds the scorer's stream: only an environment of
            // the same settings and the same scorer may begin from it.
            if other.config == self.config && same_scorer {
                other.starts = Arc::clone(&self.starts);
            }
        }
        Ok(())
    }

    /// Which start the reset `seed` draws: 0 (the beginning) or, with
    /// probability `start_along`, one along the course, uniformly.
    fn pick_start(&self, seed: u64) -> usize {
        use rand::{Rng, SeedableRng};
        let along = self.starts.len().saturating_sub(1);
        if along == 0 || self.config.start_along <= 0.0 {
            return 0;
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        if rng.random::<f64>() < self.config.start_along {
            1 + rng.random_range(0..along)
        } else {
            0
        }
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
                dt: self.action_period(),
                goal: self.goal(),
                ghost: self.ghost.as_ref().map_or(o.tip, |g| g.position(o.tip)),
            },
        )
    }

    /// The current goal, world, m.
    fn goal(&self) -> [f64; 3] {
        let course = self.sim.course();
        match self.config.goal_rule {
            GoalRule::Ball => self.goals.goal(course),
            GoalRule::Gates => gates_goal(course, self.sim.next_gate()),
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
        let finish = self.sim.course().finish().is_some();
        EpisodeReport {
            steps: self.steps,
            time: o.time - self.t0,
            goals: match self.config.goal_rule {
                GoalRule::Ball => self.goals.reached,
                GoalRule::Gates => {
                    self.gates_passed() + usize::from(finish && self.sim.exercise_complete())
                }
            },
            goals_total: self.sim.course().gates.len()
                + usize::from(finish && self.config.goal_rule == GoalRule::Gates),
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
            rewards: Vec::new(),
        }
    }
}

impl Env for ExcavatorEnv {
    fn obs_dim(&self) -> usize {
        self.config.observation.width()
    }

    fn act_dim(&self) -> usize {
        4 + usize::from(self.config.guide_pace)
    }

    fn reward_parts(&self) -> Vec<&'static str> {
        vec!["task", "dynamic", "safety"]
    }

    fn reset(&mut self, seed: u64) -> Result<Vec<f64>, PpoError> {
        self.prepare_starts()?;
        let i = self.pick_start(seed);
        let start = &self.starts[i];
        self.sim.restore(&start.sim);
        self.stream = start.stream.clone();
        self.learned = start.learned;
        self.goals = GoalTracker {
            reached: start.goals_reached,
        };
        self.ghost = start.ghost.clone();
        self.steps = 0;
        self.scores = (0.0, 0.0, 0);
        self.returns = [0.0; 3];
        self.t0 = self.sim.output().time;
        self.prev = self.points();
        self.move_ghost();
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
                (d, reached, self.sim.exercise_complete())
            }
        };
        let parts = self
            .config
            .reward_parts(d, reached, completed.then_some(self.steps), self.learned)
            .to_vec();
        let w = self.config.effective_weights();
        let reward = parts.iter().zip(w).map(|(p, w)| p * w).sum();
        for (r, p) in self.returns.iter_mut().zip(&parts) {
            *r += p;
        }
        let terminated = completed || self.sim.output().done;
        if self.config.guide_pace {
            if let Some(ghost) = self.ghost.as_mut() {
                ghost.set_pace(action.get(4).copied().unwrap_or(0.0));
            }
        }
        self.move_ghost();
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
#[path = "excavator_tests.rs"]
mod tests;
