//! The committed policy's procedure (`ppo::procedure`, `excaval ppo best`):
//! its stages chain as `--warm-start` and `--resume` do, each stage is
//! evaluated as `ppo eval` would, and the seed kept is the one with the
//! best final return on its own reward; and what that reward pays an
//! expert's drive against the committed policy's.

use excaval::operators::Style;
use excaval::ppo::eval::{episodes, summarise, Acting};
use excaval::ppo::excavator::{ExcavatorConfig, RewardMode};
use excaval::ppo::procedure::{best_policy, run_procedure, ProcedureConfig, EVAL_SEED};
use excaval::ppo::{Hyper, Policy, PolicyFile};

use crate::common::{excaval, scorer, succeeded};

#[test]
fn the_procedure_chains_its_stages_and_keeps_the_best_final_return() {
    let runs = tempfile::tempdir().expect("tmp");
    let fingerprint = excaval::identity::sha256_hex(b"the scorer's manifest");
    let config = ProcedureConfig {
        env: ExcavatorConfig {
            max_steps: 100,
            ..ExcavatorConfig::default()
        },
        hyper: Hyper {
            envs: 2,
            rollout: 32,
            minibatches: 2,
            epochs: 2,
            ..Hyper::default()
        },
        seeds: 2,
        steps: 64,
        episodes: 2,
        threads: 2,
        runs: runs.path().to_path_buf(),
        scorer_fingerprint: Some(fingerprint.clone()),
    };
    let scorer = scorer();
    let mut seen = Vec::new();
    let results =
        run_procedure(&config, &scorer, |done, total| seen.push((done, total))).expect("runs");
    assert_eq!(seen, (1..=6).map(|d| (d, 6)).collect::<Vec<_>>());
    assert_eq!(results.len(), 2);
    for r in &results {
        let task_dir = runs.path().join(format!("task-seed{}", r.seed));
        let task = PolicyFile::load(&task_dir.join("policy.json")).expect("the task policy");
        assert_eq!(task.global_step, 64);
        let file = PolicyFile::load(&r.dir.join("policy.json")).expect("the candidate");
        let env: ExcavatorConfig = serde_json::from_value(file.env.clone()).expect("env");
        assert_eq!(env.reward, RewardMode::DynamicSafety);
        assert_eq!(file.global_step, 128, "begun for 64 steps, resumed to 128");
        assert_eq!(file.seed, r.seed);
        assert_eq!(
            file.scorer_fingerprint.as_deref(),
            Some(fingerprint.as_str())
        );
        let from = file.begun_from.clone().expect("begun from the task run");
        assert_eq!((from.reward.as_str(), from.seed), ("task", r.seed));
        assert_eq!(from.dir, task_dir.display().to_string());
        // The stage's figures are `ppo eval`'s for that policy.
        let again = summarise(
            &episodes(
                Some(&file.policy().expect("policy")),
                &env,
                Some(&scorer),
                Acting::Sampled,
                2,
                EVAL_SEED,
            )
            .expect("eval"),
        );
        assert_eq!(again, r.resumed.summary);
        let own: f64 = again.returns.iter().sum();
        assert_eq!(r.resumed.own_return, own, "weights 1, 1, 1");
    }
    let (kept, file) = best_policy(&results).expect("a seed");
    let top = results
        .iter()
        .max_by(|a, b| a.resumed.own_return.total_cmp(&b.resumed.own_return))
        .expect("two");
    assert_eq!(kept, top.seed);
    assert_eq!(
        file,
        PolicyFile::load(&top.dir.join("policy.json")).expect("candidate")
    );
}

#[test]
fn ppo_best_writes_the_kept_policy_and_its_onnx() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("policies/dynamic-safety.json");
    let runs = dir.path().join("runs");
    let o = excaval(&[
        "ppo",
        "best",
        "--seeds",
        "1",
        "--steps",
        "64",
        "--envs",
        "2",
        "--max-steps",
        "60",
        "--episodes",
        "1",
        "--threads",
        "2",
        "--runs",
        runs.to_str().expect("utf-8"),
        "--out",
        out.to_str().expect("utf-8"),
    ]);
    succeeded(&o);
    let table = String::from_utf8_lossy(&o.stdout);
    assert!(table.contains("| 1 (kept) |"), "{table}");
    let file = PolicyFile::load(&out).expect("the kept policy");
    assert_eq!(
        file,
        PolicyFile::load(&runs.join("dynamic-safety-seed1/policy.json")).expect("its run's")
    );
    let onnx = std::fs::read(out.with_extension("onnx")).expect("its ONNX");
    assert_eq!(
        onnx,
        excaval::ppo::onnx::policy_onnx(&file).expect("export")
    );
}

/// The committed dynamic+safety policy and the environment it trained in.
fn committed_policy() -> (Policy, ExcavatorConfig) {
    let file = PolicyFile::load(&committed_policy_path()).expect("the committed policy");
    let env = serde_json::from_value(file.env.clone()).expect("env");
    (file.policy().expect("policy"), env)
}

fn committed_policy_path() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("models/policies/dynamic-safety.json")
}

/// The committed policy's reward pays an expert's drive more than the
/// committed policy's: the named `smooth` operator, driving the policy's own
/// environment (gates rule, 1,133 rpm) from the course's beginning,
/// completes the course with no infraction inside the paper's expert
/// ranges on all three engine averages, and earns more of that reward than
/// the policy's mean action (measured: 8,426 against 6,126), which drives
/// the course in 12 s at 48 % torque. So #11 §5's engine goal is one PPO's
/// search does not reach, not one the reward stands against (docs/PPO.md,
/// "Towards §5, session 30").
#[test]
fn the_committed_reward_pays_the_scripted_expert_more_than_the_committed_policy() {
    let (policy, env) = committed_policy();
    let scorer = scorer();
    let run = |acting| {
        summarise(
            &episodes(Some(&policy), &env, Some(&scorer), acting, 1, EVAL_SEED).expect("eval"),
        )
    };
    let expert = run(Acting::Scripted(Style::Smooth));
    let trained = run(Acting::Mean);
    assert_eq!(
        (expert.completed, expert.infractions_total),
        (1.0, 0.0),
        "{expert:?}"
    );
    for (value, lo, hi) in [
        (expert.torque_avg, 24.0, 34.0),
        (expert.power_avg, 10.0, 20.0),
        (expert.fuel_avg, 3.0, 5.0),
    ] {
        assert!(
            (lo..=hi).contains(&value),
            "{value} outside {lo}–{hi}: {expert:?}"
        );
    }
    let own = |s: &excaval::ppo::eval::EvalSummary| -> f64 {
        s.returns.iter().zip(env.weights).map(|(r, w)| r * w).sum()
    };
    assert!(
        own(&expert) > own(&trained),
        "expert {:.1} against the policy's {:.1}",
        own(&expert),
        own(&trained)
    );
}

/// Why PPO leaves the expert's drive (docs/PPO.md, "Towards §5, session
/// 31"): the learner maximises the discounted return, not the return an
/// evaluation counts. With the committed reward (completion credit at full
/// value) and PPO's γ 0.99 the committed policy's haste is worth more from
/// the start than the scripted expert's drive, though its return is less;
/// with the credit discounted at the learner's γ and γ = 0.999 (a horizon of
/// 100 s, the course's scale) the expert's drive is worth more.
#[test]
fn the_learners_discount_values_haste_above_the_expert_until_it_spans_the_course() {
    let (policy, committed) = committed_policy();
    let scorer = scorer();
    let value = |env: &ExcavatorConfig, acting, gamma| {
        episodes(Some(&policy), env, Some(&scorer), acting, 1, EVAL_SEED).expect("eval")[0]
            .discounted_return(gamma)
    };
    let (expert, trained) = (Acting::Scripted(Style::Smooth), Acting::Mean);
    let (e, t) = (
        value(&committed, expert, 0.99),
        value(&committed, trained, 0.99),
    );
    assert!(
        t > e,
        "γ 0.99, committed credit: policy {t:.1}, expert {e:.1}"
    );
    let matched = ExcavatorConfig {
        credit_discount: 0.999,
        ..committed.clone()
    };
    let (e, t) = (
        value(&matched, expert, 0.999),
        value(&matched, trained, 0.999),
    );
    assert!(e > t, "γ 0.999, credit 0.999: expert {e:.1}, policy {t:.1}");
}

/// `ppo eval --gamma` reports, per discount, the mean of each episode's
/// discounted return; at γ 1 it is the weighted sum of the parts' returns
/// the same command reports, and a discount outside (0, 1] is refused.
#[test]
fn ppo_eval_reports_discounted_returns_that_sum_to_the_return_at_gamma_one() {
    let path = committed_policy_path();
    let (_, env) = committed_policy();
    let path = path.to_str().expect("utf-8");
    let o = excaval(&[
        "ppo",
        "eval",
        path,
        "--episodes",
        "1",
        "--mean",
        "--json",
        "--gamma",
        "0.99,1",
    ]);
    succeeded(&o);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    let d = v["discounted_returns"]
        .as_array()
        .expect("discounted returns");
    let at = |k: usize| d[k]["mean"].as_f64().expect("a mean");
    let returns: Vec<f64> = serde_json::from_value(v["mean"]["returns"].clone()).expect("returns");
    let weighted: f64 = returns
        .iter()
        .zip(env.effective_weights())
        .map(|(r, w)| r * w)
        .sum();
    assert!(
        (at(1) - weighted).abs() < 1e-6 * weighted.abs(),
        "{} vs {weighted}",
        at(1)
    );
    assert!(at(0) < at(1), "discounting a positive reward lowers it");
    let bad = excaval(&["ppo", "eval", path, "--episodes", "1", "--gamma", "1.5"]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--gamma"));
}
