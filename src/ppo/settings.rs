//! The excavator environment's settings: the reward modes and forms, and
//! [`ExcavatorConfig`], which every policy file records.

use serde::{Deserialize, Serialize};

use super::observe::{GoalRule, ObsKind};
use super::PpoError;

/// Simulated time between two starts along the course, s: a start every
/// 5 s of the scripted expert's drive (about 50 on the default course at
/// 1,133 rpm, 40 at 1,800), close enough that every path and every lift
/// between arcs has several.
pub const START_SPACING: f64 = 5.0;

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

/// The dense dynamic reward of a scored point: of its prediction error
/// (a single model), or the mean over the dynamics ensemble of each
/// member's [`dense_reward`] of its own KL, as the display score averages
/// the members'.
pub fn dense_dynamic(scorer: &crate::score::Scorer, p: &crate::score::StepScore) -> f64 {
    let mut calibrations = scorer.dynamic_calibrations();
    let n = calibrations.len().max(1) as f64;
    match p.error_dynamic {
        Some(error) => calibrations.next().map_or(0.0, |c| dense_reward(&c, error)),
        None => {
            calibrations
                .zip(&p.kl_dynamic_members)
                .map(|(c, kl)| dense_reward(&c, *kl))
                .sum::<f64>()
                / n
        }
    }
}

/// Σ_{k=1}^{n} γᵏ: the weight of n steps after this one, each discounted
/// by γ per step (n when γ = 1).
fn discounted_steps(n: usize, gamma: f64) -> f64 {
    if gamma >= 1.0 {
        n as f64
    } else {
        gamma * (1.0 - gamma.powi(n.min(i32::MAX as usize) as i32)) / (1.0 - gamma)
    }
}

fn is_one(x: &f64) -> bool {
    *x == 1.0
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
    /// R_G's value with the teeth on the goal: R_G = `goal_offset` −
    /// ‖G − B‖/`goal_scale` (the paper's 1). At 0 R_G is a pure distance
    /// cost that pays nothing for lingering: the paper's positive R_G at
    /// every step is one reason a policy may drive slower than it must
    /// (docs/PPO.md, "The pacing guide" item 10). Left out of a policy file
    /// at 1.
    #[serde(skip_serializing_if = "is_one")]
    pub goal_offset: f64,
    /// Added to R_G on the step a goal is reached (0: the paper's R_G).
    /// The paper's R_G alone pays for standing near a goal: each goal
    /// reached moves the target further off, so R_G drops (docs/PPO.md).
    pub goal_bonus: f64,
    /// On completing the course, credit every reward part for each step
    /// left to `max_steps` as if the teeth rested on the last goal (R_G = `goal_offset`,
    /// R_D and R_S held at their last values; [`Self::reward_parts`]):
    /// finishing early then pays what standing still would have (false: the
    /// paper's, where completing ends the stream of positive rewards and so
    /// costs return).
    pub completion_credit: bool,
    /// Per-step discount of the completion credit, in (0, 1]: the step k
    /// after completing is credited γᵏ times its part, so the credit is the
    /// discounted return of the steps it replaces, as the learner values
    /// them (1: every step left at full value, sessions 12–16 — for a
    /// learner with γ < 1 that pays finishing far more than standing at the
    /// last goal would, up to (max_steps − steps)·(1 − γ) times, a premium
    /// on haste; docs/PPO.md).
    pub credit_discount: f64,
    /// Share of training episodes, in [0, 1], that start along the course
    /// — at a moment of the scripted expert's drive of it, one of every
    /// [`START_SPACING`] s, drawn from the reset seed — instead of at its
    /// beginning (0: the paper's, every episode from the start). A curriculum
    /// of states the policy would otherwise reach only after learning what
    /// comes before them; `ppo eval` sets it to 0.
    pub start_along: f64,
    /// A fifth action, in [−1, 1], that sets the pacing guide's pace
    /// (`ghost` observation only): 2^a times the expert's
    /// ([`super::ghost::GUIDE_PACE_OCTAVES`]), never sent to the machine —
    /// so the policy chooses how fast to drive the course and the reward,
    /// not the guide, decides it (docs/PPO.md, "The pacing guide" item 7).
    /// Left out of a policy file when off.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub guide_pace: bool,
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
            goal_offset: 1.0,
            goal_bonus: 0.0,
            completion_credit: false,
            credit_discount: 1.0,
            start_along: 0.0,
            guide_pace: false,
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
        if !(0.0..=1.0).contains(&self.goal_offset) {
            return bad("goal_offset must be in [0, 1] (1: the paper's R_G; 0: a distance cost)");
        }
        if !(self.goal_bonus.is_finite() && (0.0..=1e4).contains(&self.goal_bonus)) {
            return bad("goal_bonus must be in [0, 10000]");
        }
        if !(self.engine_speed.is_finite() && self.engine_speed > 0.0) {
            return bad("engine_speed must be a positive rpm");
        }
        if !(self.credit_discount > 0.0 && self.credit_discount <= 1.0) {
            return bad("credit_discount must be in (0, 1]");
        }
        if !(0.0..=1.0).contains(&self.start_along) {
            return bad("start_along must be a share in [0, 1]");
        }
        if self.guide_pace && self.observation != ObsKind::Ghost {
            return bad("guide_pace needs the `ghost` observation (the guide it paces)");
        }
        Ok(())
    }

    /// The reward parts of one action, [R_G, R_D, R_S]: R_G from `d`, the
    /// teeth's distance to the goal, m (before a reached goal moves on), and
    /// `reached`, the goals reached by this action; R_D and R_S the learned
    /// parts as held now (`learned`). `completed_at` is the action count
    /// when it completed the course: with `completion_credit` every part is
    /// then credited for each step left to `max_steps` at what standing at
    /// the last goal would pay — R_G = `goal_offset` (the paper's 1), the learned parts held at their
    /// last point as between scorer points — so that ending the episode
    /// early never costs return. (Crediting R_G alone, as session 12 did,
    /// left completing worth less than hovering under the learned parts:
    /// the ended episode stops paying R_D + R_S, up to 2 a step.)
    pub fn reward_parts(
        &self,
        d: f64,
        reached: usize,
        completed_at: Option<usize>,
        learned: [f64; 2],
    ) -> [f64; 3] {
        let left = match (completed_at, self.completion_credit) {
            (Some(steps), true) => {
                discounted_steps(self.max_steps.saturating_sub(steps), self.credit_discount)
            }
            _ => 0.0,
        };
        let goal = self.goal_offset - d / self.goal_scale + self.goal_bonus * reached as f64;
        [
            goal + self.goal_offset * left,
            learned[0] * (1.0 + left),
            learned[1] * (1.0 + left),
        ]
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_goal_bonus_and_the_completion_credit_are_off_by_default_and_pay_as_documented() {
        let close = |a: [f64; 3], b: [f64; 3]| {
            for (x, y) in a.iter().zip(b) {
                assert!((x - y).abs() < 1e-12, "{a:?} vs {b:?}");
            }
        };
        let learned = [0.5, -0.25];
        // The paper's R_G, and the learned parts as held.
        let paper = ExcavatorConfig::default();
        close(paper.reward_parts(2.0, 0, None, learned), [0.8, 0.5, -0.25]);
        close(
            paper.reward_parts(0.5, 1, Some(300), learned),
            [0.95, 0.5, -0.25],
        );
        let shaped = ExcavatorConfig {
            goal_bonus: 5.0,
            completion_credit: true,
            max_steps: 1_000,
            ..ExcavatorConfig::default()
        };
        close(
            shaped.reward_parts(2.0, 0, None, learned),
            [0.8, 0.5, -0.25],
        );
        close(
            shaped.reward_parts(0.5, 1, None, learned),
            [5.95, 0.5, -0.25],
        );
        // Completing at action 300 of 1,000: 700 more steps at R_G = 1 and
        // at the held learned parts (a penalty held is credited too).
        close(
            shaped.reward_parts(0.5, 1, Some(300), learned),
            [705.95, 0.5 * 701.0, -0.25 * 701.0],
        );
        close(
            shaped.reward_parts(0.5, 1, Some(1_200), learned),
            [5.95, 0.5, -0.25],
        );
        // Discounted: the step k after completing weighs γᵏ, so 3 steps left
        // at γ = 0.5 weigh 0.5 + 0.25 + 0.125.
        let discounted = ExcavatorConfig {
            credit_discount: 0.5,
            ..shaped.clone()
        };
        close(
            discounted.reward_parts(0.5, 1, Some(997), learned),
            [5.95 + 0.875, 0.5 * 1.875, -0.25 * 1.875],
        );
        // At the learner's γ the credit is the discounted return of standing
        // at the last goal: R_G = 1 a step for 700 steps, summed step by step.
        let at_gamma = ExcavatorConfig {
            credit_discount: 0.99,
            ..shaped.clone()
        };
        let standing: f64 = (1..=700).map(|k| 0.99f64.powi(k)).sum();
        close(
            at_gamma.reward_parts(0.0, 0, Some(300), [0.0; 2]),
            [1.0 + standing, 0.0, 0.0],
        );
        // A distance cost (goal_offset 0): R_G one less on every step, and
        // nothing credited for the steps left, since standing at the last
        // goal pays 0; the learned parts' credit is the same.
        let cost = ExcavatorConfig {
            goal_offset: 0.0,
            ..shaped.clone()
        };
        close(cost.reward_parts(2.0, 0, None, learned), [-0.2, 0.5, -0.25]);
        close(
            cost.reward_parts(0.5, 1, Some(300), learned),
            [4.95, 0.5 * 701.0, -0.25 * 701.0],
        );
        // At the paper's 1 the setting is left out of a policy file, so
        // files written before it existed keep their bytes.
        let json = serde_json::to_string(&shaped).expect("json");
        assert!(!json.contains("goal_offset"), "{json}");
        assert!(serde_json::to_string(&cost)
            .expect("json")
            .contains("\"goal_offset\":0.0"));
        for bad in [
            ExcavatorConfig {
                goal_bonus: f64::NAN,
                ..ExcavatorConfig::default()
            },
            ExcavatorConfig {
                credit_discount: 0.0,
                ..ExcavatorConfig::default()
            },
            ExcavatorConfig {
                credit_discount: f64::NAN,
                ..ExcavatorConfig::default()
            },
            ExcavatorConfig {
                credit_discount: 1.5,
                ..ExcavatorConfig::default()
            },
            ExcavatorConfig {
                goal_offset: f64::NAN,
                ..ExcavatorConfig::default()
            },
            ExcavatorConfig {
                goal_offset: -0.5,
                ..ExcavatorConfig::default()
            },
        ] {
            assert!(bad.validate().is_err(), "{bad:?}");
        }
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
