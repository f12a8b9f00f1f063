//! The committed policy's procedure (docs/PPO.md, "The committed policy"):
//! on each seed a `task` policy, then `dynamic+safety` begun from it
//! (`--warm-start`), then that run resumed for as many steps again (its
//! learning rate annealed a second time); every stage's policy evaluated on
//! sampled episodes from the course's beginning, and the final policy with
//! the highest return on its own reward kept.
//!
//! Why this procedure: from random weights the learned parts pay a policy
//! that stands still about as much as one that drives, so D+S rarely learns
//! to drive; begun from a policy that already completes the course, the
//! safety reward takes its infractions away (measured in sessions 16–30).

use std::path::PathBuf;

use serde::Serialize;

use super::checkpoint::PolicyFile;
use super::eval::{episodes, summarise, Acting, EvalSummary};
use super::excavator::{ExcavatorConfig, RewardMode};
use super::run::{load_checkpoint, run, warm_start_from, Start, TrainConfig};
use super::train::Hyper;
use super::PpoError;
use crate::score::Scorer;

/// Seed of the first evaluation episode's sampling (episode k: this + k),
/// `excaval ppo eval`'s default, so a stage's figures are the ones that
/// command prints for its policy.
pub const EVAL_SEED: u64 = 1_000;

/// The procedure's settings.
#[derive(Debug, Clone)]
pub struct ProcedureConfig {
    /// The environment of every stage (its `reward` is set per stage).
    pub env: ExcavatorConfig,
    /// PPO's hyperparameters.
    pub hyper: Hyper,
    /// Seeds 1…`seeds`.
    pub seeds: usize,
    /// Environment steps of each stage (the resumed stage trains as many
    /// again, to twice this).
    pub steps: u64,
    /// Sampled evaluation episodes per stage.
    pub episodes: usize,
    /// Threads stepping the environments (the results do not depend on it).
    pub threads: usize,
    /// Where the runs' folders go (`task-seed<k>`, `dynamic-safety-seed<k>`).
    pub runs: PathBuf,
    /// SHA-256 of the scorer's manifest, recorded in every run.
    pub scorer_fingerprint: Option<String>,
}

/// One stage's evaluation.
#[derive(Debug, Clone, Serialize)]
pub struct StageResult {
    /// Means over the episodes.
    pub summary: EvalSummary,
    /// Episodes with no infraction.
    pub clean: usize,
    /// Return on the stage's own reward (the parts weighted as it trained),
    /// mean over the episodes.
    pub own_return: f64,
}

/// One seed's three stages.
#[derive(Debug, Clone, Serialize)]
pub struct SeedResult {
    /// The seed.
    pub seed: u64,
    /// The `task` policy.
    pub task: StageResult,
    /// `dynamic+safety` begun from it.
    pub begun: StageResult,
    /// That run resumed to twice the steps: the seed's candidate.
    pub resumed: StageResult,
    /// The candidate's run folder (its `policy.json` is the candidate).
    pub dir: PathBuf,
}

/// Run the procedure on every seed; `progress(done, total)` per stage.
pub fn run_procedure(
    c: &ProcedureConfig,
    scorer: &Scorer,
    mut progress: impl FnMut(usize, usize),
) -> Result<Vec<SeedResult>, PpoError> {
    let total = 3 * c.seeds;
    let task_env = ExcavatorConfig {
        reward: RewardMode::Task,
        ..c.env.clone()
    };
    let ds_env = ExcavatorConfig {
        reward: RewardMode::DynamicSafety,
        ..c.env.clone()
    };
    let config = |env: &ExcavatorConfig, seed: u64, steps: u64, dir: PathBuf| TrainConfig {
        env: env.clone(),
        hyper: c.hyper.clone(),
        seed,
        total_steps: steps,
        threads: c.threads,
        out: dir,
        checkpoint_every: 10,
        scorer_fingerprint: c.scorer_fingerprint.clone(),
    };
    let mut out = Vec::with_capacity(c.seeds);
    for seed in 1..=c.seeds as u64 {
        let done = 3 * (seed as usize - 1);
        let task_dir = c.runs.join(format!("task-seed{seed}"));
        let task = run(
            &config(&task_env, seed, c.steps, task_dir.clone()),
            Start::Fresh,
            Some(scorer),
            |_, _| {},
        )?;
        let task = evaluate(
            &task.learner.policy(),
            &task_env,
            scorer,
            c.episodes,
            Acting::Sampled,
        )?;
        progress(done + 1, total);
        let dir = c.runs.join(format!("dynamic-safety-seed{seed}"));
        let begun = run(
            &config(&ds_env, seed, c.steps, dir.clone()),
            warm_start_from(&task_dir)?,
            Some(scorer),
            |_, _| {},
        )?;
        let begun = evaluate(
            &begun.learner.policy(),
            &ds_env,
            scorer,
            c.episodes,
            Acting::Sampled,
        )?;
        progress(done + 2, total);
        let resumed = run(
            &config(&ds_env, seed, 2 * c.steps, dir.clone()),
            Start::Resume(Box::new(load_checkpoint(&dir)?)),
            Some(scorer),
            |_, _| {},
        )?;
        let resumed = evaluate(
            &resumed.learner.policy(),
            &ds_env,
            scorer,
            c.episodes,
            Acting::Sampled,
        )?;
        progress(done + 3, total);
        out.push(SeedResult {
            seed,
            task,
            begun,
            resumed,
            dir,
        });
    }
    Ok(out)
}

/// `n` episodes of `policy` acting as `acting` says (from [`EVAL_SEED`]),
/// summarised, with the clean ones counted and the return on `env`'s own
/// reward.
pub(crate) fn evaluate(
    policy: &super::Policy,
    env: &ExcavatorConfig,
    scorer: &Scorer,
    n: usize,
    acting: Acting,
) -> Result<StageResult, PpoError> {
    let reports = episodes(Some(policy), env, Some(scorer), acting, n, EVAL_SEED)?;
    let summary = summarise(&reports);
    let own_return = summary
        .returns
        .iter()
        .zip(env.weights)
        .map(|(r, w)| r * w)
        .sum();
    Ok(StageResult {
        clean: reports
            .iter()
            .filter(|r| r.infractions_total == 0.0)
            .count(),
        own_return,
        summary,
    })
}

/// The seed whose final policy has the highest return on its own reward
/// (the lower seed on a tie); `None` for no seeds.
pub fn best(results: &[SeedResult]) -> Option<&SeedResult> {
    results.iter().reduce(|best, r| {
        if r.resumed.own_return > best.resumed.own_return {
            r
        } else {
            best
        }
    })
}

/// The best seed's policy file, as its run wrote it.
pub fn best_policy(results: &[SeedResult]) -> Result<(u64, PolicyFile), PpoError> {
    let b = best(results).ok_or_else(|| PpoError::Config("no seeds".into()))?;
    Ok((b.seed, PolicyFile::load(&b.dir.join("policy.json"))?))
}

/// The seeds' table: per stage gates, infractions, clean episodes of the
/// evaluated ones, and the final stage's torque and own return; the kept
/// seed marked.
pub fn markdown(results: &[SeedResult]) -> String {
    let kept = best(results).map(|b| b.seed);
    let cell = |s: &StageResult| {
        format!(
            "{:.1}; {:.1}; {} of {}",
            s.summary.goals, s.summary.infractions_total, s.clean, s.summary.episodes
        )
    };
    let mut out = String::from(
        "| seed | task: gates; infractions; clean | D+S begun | D+S resumed | torque % | own return |\n|---|---|---|---|---|---|\n",
    );
    for r in results {
        out.push_str(&format!(
            "| {}{} | {} | {} | {} | {:.1} | {:.1} |\n",
            r.seed,
            if kept == Some(r.seed) { " (kept)" } else { "" },
            cell(&r.task),
            cell(&r.begun),
            cell(&r.resumed),
            r.resumed.summary.torque_avg,
            r.resumed.own_return,
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stage(own_return: f64) -> StageResult {
        StageResult {
            summary: EvalSummary::default(),
            clean: 0,
            own_return,
        }
    }

    fn seed(seed: u64, own_return: f64) -> SeedResult {
        SeedResult {
            seed,
            task: stage(0.0),
            begun: stage(0.0),
            resumed: stage(own_return),
            dir: PathBuf::from(format!("d{seed}")),
        }
    }

    #[test]
    fn the_best_seed_is_the_highest_final_return_and_the_lower_seed_on_a_tie() {
        assert!(best(&[]).is_none());
        let r = [seed(1, 5.0), seed(2, 7.0), seed(3, 7.0), seed(4, -1.0)];
        assert_eq!(best(&r).map(|b| b.seed), Some(2));
        assert!(markdown(&r).contains("| 2 (kept) |"), "{}", markdown(&r));
    }
}
