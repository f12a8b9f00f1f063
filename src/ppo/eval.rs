//! Running a trained policy: episodes in the training environment, each
//! reported with the paper's Table 5 columns and more.

use rand::SeedableRng;
use serde::Serialize;

use super::checkpoint::Policy;
use super::env::Env;
use super::excavator::{EpisodeReport, ExcavatorConfig, ExcavatorEnv};
use super::PpoError;
use crate::operators::{Observation, ScriptedOperator};
use crate::score::Scorer;

/// How a policy acts when evaluated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Acting {
    /// Sample its Gaussian, seeded per episode (as it trained).
    Sampled,
    /// The mean (every episode alike: the environment is deterministic).
    Mean,
    /// Uniform random actions in [−1, 1], seeded per episode (a baseline).
    Random,
    /// A scripted operator of this style drives (a baseline from the other
    /// end: the named `smooth` operator drives like the experts), deciding
    /// once per action on the simulator's state; no policy is read.
    Scripted(crate::operators::Style),
    /// [`Acting::Scripted`] at another pace: the style's profile with its
    /// bucket speed at this percentage (100 drives as `Scripted`) — the
    /// same hands faster or slower, to ask which pace a reward pays most
    /// (docs/PPO.md, "The pacing guide" item 7).
    ScriptedAtPace(crate::operators::Style, u32),
}

/// The scripted operator `acting` names, at `env`'s dial (none for a
/// policy or random actions).
fn scripted(acting: Acting, env: &ExcavatorEnv) -> Option<ScriptedOperator> {
    let (style, percent) = match acting {
        Acting::Scripted(style) => (style, 100),
        Acting::ScriptedAtPace(style, percent) => (style, percent),
        _ => return None,
    };
    let mut operator = env.scripted_operator(style);
    // The pacing guide's own mechanism (a factor of 1 changes no bit).
    operator.set_pace_factor(f64::from(percent) / 100.0);
    Some(operator)
}

/// Run `episodes` episodes; episode `k` seeds its sampling with `seed + k`.
pub fn episodes(
    policy: Option<&Policy>,
    config: &ExcavatorConfig,
    scorer: Option<&Scorer>,
    acting: Acting,
    episodes: usize,
    seed: u64,
) -> Result<Vec<EpisodeReport>, PpoError> {
    // A trainee's session starts at the course's beginning, and so does
    // every evaluated episode, whatever the policy trained from.
    let config = ExcavatorConfig {
        start_along: 0.0,
        ..config.clone()
    };
    let mut env = ExcavatorEnv::new(config, scorer.cloned())?;
    if let Some(p) = policy {
        if p.obs_dim() != env.obs_dim() {
            return Err(PpoError::Config(format!(
                "the policy reads {} observations, the environment gives {}",
                p.obs_dim(),
                env.obs_dim()
            )));
        }
    }
    let act_dim = env.act_dim();
    let mut out = Vec::with_capacity(episodes);
    for k in 0..episodes {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed.wrapping_add(k as u64));
        let mut obs = env.reset(k as u64)?;
        let mut rewards = Vec::new();
        let mut operator = scripted(acting, &env);
        loop {
            let action = match (policy, acting, operator.as_mut()) {
                (_, _, Some(op)) => {
                    // One decision per action, at the action's period.
                    let sp = op.act(&Observation::of(env.sim()), env.action_period());
                    sp.as_array().to_vec()
                }
                (Some(p), Acting::Mean, _) => p.act(&obs),
                (Some(p), Acting::Sampled, _) => p.sample(&obs, &mut rng),
                _ => {
                    use rand::Rng;
                    (0..act_dim).map(|_| rng.random_range(-1.0..=1.0)).collect()
                }
            };
            let t = env.step(&action)?;
            rewards.push(t.reward);
            obs = t.obs;
            if t.terminated || t.truncated {
                break;
            }
        }
        out.push(EpisodeReport {
            rewards,
            ..env.report()
        });
    }
    Ok(out)
}

/// Means over episodes.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct EvalSummary {
    /// Episodes.
    pub episodes: usize,
    /// Share of episodes that reached every goal.
    pub completed: f64,
    /// Mean goals reached.
    pub goals: f64,
    /// Mean episode time, s.
    pub time: f64,
    /// Mean session torque average, %.
    pub torque_avg: f64,
    /// Mean session power average, %.
    pub power_avg: f64,
    /// Mean session fuel-rate average, L/h (the paper's Table 5: "%").
    pub fuel_avg: f64,
    /// Mean total infractions.
    pub infractions_total: f64,
    /// Mean of each infraction counter.
    pub infractions: [f64; 6],
    /// Mean rubric score.
    pub rubric: f64,
    /// Mean learned dynamic score, when scored.
    pub dynamic_score: Option<f64>,
    /// Mean learned safety score, when scored.
    pub safety_score: Option<f64>,
    /// Mean return of each reward part.
    pub returns: [f64; 3],
}

/// The means of `reports`.
pub fn summarise(reports: &[EpisodeReport]) -> EvalSummary {
    let n = reports.len().max(1) as f64;
    let mean = |f: &dyn Fn(&EpisodeReport) -> f64| reports.iter().map(f).sum::<f64>() / n;
    let opt = |f: &dyn Fn(&EpisodeReport) -> Option<f64>| {
        let v: Vec<f64> = reports.iter().filter_map(f).collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    };
    EvalSummary {
        episodes: reports.len(),
        completed: mean(&|r| f64::from(u8::from(r.goals >= r.goals_total))),
        goals: mean(&|r| r.goals as f64),
        time: mean(&|r| r.time),
        torque_avg: mean(&|r| r.torque_avg),
        power_avg: mean(&|r| r.power_avg),
        fuel_avg: mean(&|r| r.fuel_avg),
        infractions_total: mean(&|r| r.infractions_total),
        infractions: std::array::from_fn(|k| mean(&|r| r.infractions[k])),
        rubric: mean(&|r| r.rubric),
        dynamic_score: opt(&|r| r.dynamic_score),
        safety_score: opt(&|r| r.safety_score),
        returns: std::array::from_fn(|k| mean(&|r| r.returns[k])),
    }
}

/// A Markdown table: one row per episode and the mean.
pub fn markdown(reports: &[EpisodeReport], s: &EvalSummary) -> String {
    let opt = |v: Option<f64>| v.map_or("—".to_string(), |x| format!("{x:.1}"));
    let mut out = String::from(
        "| episode | goals | time s | torque % | power % | fuel L/h | infractions | rubric | dynamic | safety | R_G | R_D | R_S |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for (k, r) in reports.iter().enumerate() {
        out.push_str(&format!(
            "| {k} | {}/{} | {:.1} | {:.2} | {:.2} | {:.2} | {} | {} | {} | {} | {:.1} | {:.1} | {:.1} |\n",
            r.goals,
            r.goals_total,
            r.time,
            r.torque_avg,
            r.power_avg,
            r.fuel_avg,
            r.infractions_total,
            r.rubric,
            opt(r.dynamic_score),
            opt(r.safety_score),
            r.returns[0],
            r.returns[1],
            r.returns[2],
        ));
    }
    out.push_str(&format!(
        "| **mean** | {:.2} | {:.1} | {:.2} | {:.2} | {:.2} | {:.2} | {:.1} | {} | {} | {:.1} | {:.1} | {:.1} |\n",
        s.goals,
        s.time,
        s.torque_avg,
        s.power_avg,
        s.fuel_avg,
        s.infractions_total,
        s.rubric,
        opt(s.dynamic_score),
        opt(s.safety_score),
        s.returns[0],
        s.returns[1],
        s.returns[2],
    ));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_discounted_return_weighs_the_kth_reward_by_gamma_to_the_k() {
        let r = EpisodeReport {
            rewards: vec![1.0, 2.0, 4.0],
            ..EpisodeReport::default()
        };
        assert_eq!(r.discounted_return(0.5), 1.0 + 0.5 * 2.0 + 0.25 * 4.0);
        assert_eq!(r.discounted_return(1.0), 7.0);
        assert_eq!(EpisodeReport::default().discounted_return(0.99), 0.0);
    }

    /// Regression: a run holds the dial at its own setting, and a scripted
    /// operator whose habit is another (`aggressive`, `novice`: 1,800 rpm)
    /// waited for an engine speed the run never gives and never moved
    /// (0 gates in 300 s at 1,133 rpm). It now drives at the run's dial.
    #[test]
    fn every_scripted_style_drives_a_run_whose_dial_is_not_its_own() {
        use crate::operators::Style;
        use crate::ppo::excavator::GoalRule;
        let config = ExcavatorConfig {
            goal_rule: GoalRule::Gates,
            engine_speed: 1_133.0,
            max_steps: 3_000,
            ..ExcavatorConfig::default()
        };
        for style in [Style::Aggressive, Style::Novice] {
            assert_ne!(style.profile().engine_speed, config.engine_speed);
            let report = episodes(None, &config, None, Acting::Scripted(style), 1, 0)
                .expect("an episode")
                .remove(0);
            assert!(report.goals >= 1, "{}: {report:?}", style.name());
        }
    }
}
