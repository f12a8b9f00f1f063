//! The guided procedure (docs/PPO.md, "The pacing guide"): on each seed a
//! clone of the scripted expert with the `ghost` observation, then
//! `dynamic+safety` and `task` each fine-tuned from that clone with the
//! same settings; every policy (the clone too) evaluated from the course's
//! beginning, sampled as it trained and by its mean (as a live pilot
//! drives); the `dynamic+safety` policy with the highest return on its own
//! reward kept.
//!
//! Why: from random weights or from a `task` policy PPO does not reach the
//! expert's regime, although the reward pays it most (sessions 16–31); a
//! clone starts there. Both rewards from the same clone, with the same
//! settings, tell what the learned parts do to a policy that already drives
//! like an expert — the issue's §5 comparison under this procedure.

use std::path::PathBuf;

use serde::Serialize;

use super::checkpoint::PolicyFile;
pub use super::clone::CloneSettings;
use super::clone::{clone_operator, CloneConfig};
use super::eval::{Acting, EvalSummary};
use super::excavator::{ExcavatorConfig, ObsKind, RewardMode};
use super::procedure::{evaluate, StageResult};
use super::run::{run, warm_start_from, Start, TrainConfig};
use super::table5::mean_ci;
pub use super::table5::EXPERT_RANGES;
use super::train::Hyper;
use super::PpoError;
use crate::operators::Style;
use crate::score::Scorer;

/// The procedure's settings.
#[derive(Debug, Clone)]
pub struct GuidedConfig {
    /// The environment (its observation must be `ghost`; its `reward` is
    /// set per run).
    pub env: ExcavatorConfig,
    /// The clones.
    pub clone: CloneSettings,
    /// The fine-tuning's hyperparameters (both rewards alike).
    pub hyper: Hyper,
    /// Seeds 1…`seeds`.
    pub seeds: usize,
    /// Environment steps of each fine-tuning run.
    pub steps: u64,
    /// Sampled evaluation episodes per policy (and one by its mean).
    pub episodes: usize,
    /// Threads stepping the environments (the results do not depend on it).
    pub threads: usize,
    /// Where the runs' folders go (`clone-seed<k>`, `task-seed<k>`,
    /// `dynamic-safety-seed<k>`).
    pub runs: PathBuf,
    /// SHA-256 of the scorer's manifest, recorded in every run.
    pub scorer_fingerprint: Option<String>,
}

/// A policy evaluated both ways.
#[derive(Debug, Clone, Serialize)]
pub struct Evaluated {
    /// Sampled at its σ, `episodes` episodes.
    pub sampled: StageResult,
    /// By its mean action, one episode (the environment is deterministic).
    pub mean: StageResult,
}

/// One seed's three policies.
#[derive(Debug, Clone, Serialize)]
pub struct GuidedSeed {
    /// The seed (of the clone and of both fine-tuning runs).
    pub seed: u64,
    /// The clone both runs begin from.
    pub clone: Evaluated,
    /// `task` fine-tuned from it.
    pub task: Evaluated,
    /// `dynamic+safety` fine-tuned from it: the seed's candidate.
    pub dynamic_safety: Evaluated,
    /// The candidate's run folder.
    pub dir: PathBuf,
}

/// Run the procedure on every seed; `progress(done, total)` per policy.
pub fn run_guided(
    c: &GuidedConfig,
    scorer: &Scorer,
    mut progress: impl FnMut(usize, usize),
) -> Result<Vec<GuidedSeed>, PpoError> {
    if c.env.observation != ObsKind::Ghost {
        return Err(PpoError::Config(format!(
            "the guided procedure clones the pacing guide: it needs `--observation ghost`, not `{}`",
            c.env.observation.name()
        )));
    }
    let env = |reward| ExcavatorConfig {
        reward,
        ..c.env.clone()
    };
    let (task_env, ds_env) = (env(RewardMode::Task), env(RewardMode::DynamicSafety));
    let both = |e: &ExcavatorConfig, policy: &super::Policy| -> Result<Evaluated, PpoError> {
        Ok(Evaluated {
            sampled: evaluate(policy, e, scorer, c.episodes, Acting::Sampled)?,
            mean: evaluate(policy, e, scorer, 1, Acting::Mean)?,
        })
    };
    let total = 3 * c.seeds;
    let mut out = Vec::with_capacity(c.seeds);
    for seed in 1..=c.seeds as u64 {
        let done = 3 * (seed as usize - 1);
        let clone_dir = c.runs.join(format!("clone-seed{seed}"));
        let cloned = clone_operator(&CloneConfig {
            env: ds_env.clone(),
            operator: Style::Smooth,
            fit: c.clone.clone(),
            hyper: c.hyper.clone(),
            seed,
            out: clone_dir.clone(),
        })?;
        let clone = both(&ds_env, &cloned.learner.policy())?;
        progress(done + 1, total);
        let fine_tune = |e: &ExcavatorConfig, name: &str| -> Result<Evaluated, PpoError> {
            let config = TrainConfig {
                env: e.clone(),
                hyper: c.hyper.clone(),
                seed,
                total_steps: c.steps,
                threads: c.threads,
                out: c.runs.join(format!("{name}-seed{seed}")),
                checkpoint_every: 10,
                scorer_fingerprint: c.scorer_fingerprint.clone(),
            };
            let start: Start = warm_start_from(&clone_dir)?;
            let outcome = run(&config, start, Some(scorer), |_, _| {})?;
            both(e, &outcome.learner.policy())
        };
        let task = fine_tune(&task_env, "task")?;
        progress(done + 2, total);
        let dynamic_safety = fine_tune(&ds_env, "dynamic-safety")?;
        progress(done + 3, total);
        out.push(GuidedSeed {
            seed,
            clone,
            task,
            dynamic_safety,
            dir: c.runs.join(format!("dynamic-safety-seed{seed}")),
        });
    }
    Ok(out)
}

/// The seed whose `dynamic+safety` policy has the highest sampled return
/// on its own reward (the lower seed on a tie); `None` for no seeds.
pub fn best(results: &[GuidedSeed]) -> Option<&GuidedSeed> {
    results.iter().reduce(|best, r| {
        if r.dynamic_safety.sampled.own_return > best.dynamic_safety.sampled.own_return {
            r
        } else {
            best
        }
    })
}

/// The best seed's `dynamic+safety` policy file, as its run wrote it.
pub fn best_policy(results: &[GuidedSeed]) -> Result<(u64, PolicyFile), PpoError> {
    let b = best(results).ok_or_else(|| PpoError::Config("no seeds".into()))?;
    Ok((b.seed, PolicyFile::load(&b.dir.join("policy.json"))?))
}

type Column = fn(&EvalSummary) -> f64;
/// Which of a policy's two evaluations.
type How = fn(&Evaluated) -> &StageResult;

/// The report's rows: name, value, digits.
const ROWS: [(&str, Column, usize); 10] = [
    ("Avg. torque (%)", |e| e.torque_avg, 2),
    ("Avg. power (%)", |e| e.power_avg, 2),
    ("Avg. fuel consumption (L/h)", |e| e.fuel_avg, 2),
    ("Total infractions", |e| e.infractions_total, 1),
    ("Goals reached", |e| e.goals, 2),
    (
        "Share of episodes completing the course",
        |e| e.completed,
        2,
    ),
    ("Episode time (s)", |e| e.time, 1),
    ("Rubric score", |e| e.rubric, 1),
    (
        "Learned dynamic score",
        |e| e.dynamic_score.unwrap_or(f64::NAN),
        1,
    ),
    (
        "Learned safety score",
        |e| e.safety_score.unwrap_or(f64::NAN),
        1,
    ),
];

fn cell(v: &[f64], digits: usize) -> String {
    match mean_ci(v) {
        (m, Some(h)) => format!("{m:.digits$} ± {h:.digits$}"),
        (m, None) => format!("{m:.digits$}"),
    }
}

/// Whether `worse`'s 95 % interval lies wholly above `better`'s (`None`
/// with fewer than two seeds).
fn apart_above(worse: &[f64], better: &[f64]) -> Option<bool> {
    let ((w, wh), (b, bh)) = (mean_ci(worse), mean_ci(better));
    Some(w - wh? > b + bh?)
}

/// The report: the settings, each seed's three policies, their means with
/// 95 % intervals sampled and by the mean action, and the issue's §5
/// figures under this procedure, computed.
pub fn markdown(results: &[GuidedSeed], c: &GuidedConfig, command: &str, wall_s: f64) -> String {
    let h = &c.hyper;
    let mut s = String::from(
        "# The guided procedure: `dynamic+safety` and `task` fine-tuned from a clone of the expert\n\n",
    );
    s.push_str(&format!(
        "Generated by `{command}` in {wall_s:.0} s; do not edit by hand, regenerate it (docs/PPO.md, \"The pacing guide\"). Per seed: `smooth` cloned with the `ghost` observation ({} demonstrations, σ {}), then each reward fine-tuned from that clone for {} steps (γ {}, completion credit discounted at {:?}, critic warm-up {} updates, σ {}, observation statistics {}, actor learning rate {}, KL anchor β {}{}); every policy evaluated from the course's beginning on {} sampled episodes and one by its mean action (as a live pilot drives). Each cell: mean ± the half-width of a 95 % t-interval over seeds.\n\n",
        c.clone.episodes,
        c.clone.std,
        c.steps,
        h.gamma,
        c.env.credit_discount,
        h.critic_warmup,
        if h.learn_std { "learnt" } else { "kept" },
        if h.learn_obs_norm { "updated" } else { "kept" },
        h.lr_actor,
        h.anchor_kl,
        h.anchor_actions
            .map_or(String::new(), |n| format!(" on the first {n} actions")),
        c.episodes,
    ));
    if let Some(f) = &c.scorer_fingerprint {
        s.push_str(&format!(
            "Scorer: `models/manifest.json` with SHA-256 `{f}`.\n\n"
        ));
    }
    let kept = best(results).map(|b| b.seed);
    s.push_str("## Each seed (sampled)\n\n| seed | policy | gates | infractions | clean episodes | torque % | power % | fuel L/h | own return |\n|---|---|---|---|---|---|---|---|---|\n");
    for r in results {
        for (name, e) in [
            ("clone", &r.clone),
            ("task", &r.task),
            ("dynamic+safety", &r.dynamic_safety),
        ] {
            let x = &e.sampled;
            let mark = if name == "dynamic+safety" && kept == Some(r.seed) {
                " (kept)"
            } else {
                ""
            };
            s.push_str(&format!(
                "| {} | {name}{mark} | {:.1} | {:.1} | {} of {} | {:.2} | {:.2} | {:.2} | {:.1} |\n",
                r.seed, x.summary.goals, x.summary.infractions_total, x.clean, x.summary.episodes,
                x.summary.torque_avg, x.summary.power_avg, x.summary.fuel_avg, x.own_return,
            ));
        }
    }
    let pick: [(&str, How); 2] = [
        ("sampled", |e| &e.sampled),
        ("by the mean action", |e| &e.mean),
    ];
    type Policy = fn(&GuidedSeed) -> &Evaluated;
    let policies: [(&str, Policy); 3] = [
        ("clone", |r| &r.clone),
        ("task", |r| &r.task),
        ("dynamic+safety", |r| &r.dynamic_safety),
    ];
    let values = |p: Policy, k: How, f: Column| -> Vec<f64> {
        results.iter().map(|r| f(&k(p(r)).summary)).collect()
    };
    for (how, k) in pick {
        s.push_str(&format!("\n## Over seeds, {how}\n\n| | Expert (paper) | clone | task | dynamic+safety |\n|---|---|---|---|---|\n"));
        for (i, (name, f, digits)) in ROWS.iter().enumerate() {
            let expert = super::table5::EXPERT
                .get(i)
                .filter(|_| i < 4)
                .copied()
                .unwrap_or("");
            s.push_str(&format!("| {name} | {expert} |"));
            for (_, p) in policies {
                s.push_str(&format!(" {} |", cell(&values(p, k, *f), *digits)));
            }
            s.push('\n');
        }
    }
    s.push_str("\n## The issue's §5 under this procedure\n\n");
    let n = results.len();
    for (how, k) in pick {
        let ds: Vec<&StageResult> = results.iter().map(|r| k(&r.dynamic_safety)).collect();
        let clean = ds
            .iter()
            .filter(|d| d.summary.completed >= 1.0 && d.clean == d.summary.episodes)
            .count();
        let inside: Vec<usize> = (0..3)
            .map(|j| {
                let (lo, hi) = EXPERT_RANGES[j];
                ds.iter()
                    .filter(|d| (lo..=hi).contains(&ROWS[j].1(&d.summary)))
                    .count()
            })
            .collect();
        s.push_str(&format!(
            "- {how}: `dynamic+safety` completes the course with no infraction in every episode on **{clean} of {n}** seeds (the goal: at least 4 of 5); its engine averages lie inside the expert ranges on torque {} of {n}, power {} of {n}, fuel {} of {n} seeds (the goal: all three).\n",
            inside[0], inside[1], inside[2]
        ));
        let apart: Vec<String> = [3usize, 0, 1, 2]
            .iter()
            .map(|&j| {
                let (t, d) = (
                    values(|r| &r.task, k, ROWS[j].1),
                    values(|r| &r.dynamic_safety, k, ROWS[j].1),
                );
                let verdict = match apart_above(&t, &d) {
                    Some(true) => "task worse, intervals apart",
                    Some(false) => "intervals not apart",
                    None => "one seed: no interval",
                };
                format!(
                    "{} {} against {} ({verdict})",
                    ROWS[j].0,
                    cell(&t, ROWS[j].2),
                    cell(&d, ROWS[j].2)
                )
            })
            .collect();
        s.push_str(&format!("- {how}, `task` against `dynamic+safety`: {} (the goal: task worse with intervals apart on infractions and the engine averages).\n", apart.join("; ")));
    }
    s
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

    fn seed(seed: u64, own_return: f64) -> GuidedSeed {
        let both = |r| Evaluated {
            sampled: stage(r),
            mean: stage(r),
        };
        GuidedSeed {
            seed,
            clone: both(0.0),
            task: both(1e9),
            dynamic_safety: both(own_return),
            dir: PathBuf::from(format!("d{seed}")),
        }
    }

    #[test]
    fn the_kept_seed_is_the_best_dynamic_safety_policy_and_the_lower_seed_on_a_tie() {
        assert!(best(&[]).is_none());
        let r = [seed(1, 5.0), seed(2, 7.0), seed(3, 7.0), seed(4, -1.0)];
        assert_eq!(
            best(&r).map(|b| b.seed),
            Some(2),
            "task's return is not read"
        );
    }
}
