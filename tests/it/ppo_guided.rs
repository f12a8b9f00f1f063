//! The guided procedure (`ppo::guided`, `excaval ppo guided`): each seed's
//! clone is the source of both fine-tuning runs, every policy is evaluated
//! as `ppo eval` would, the kept policy is the best `dynamic+safety` one;
//! and the committed guided policy drives as its report says.

use excaval::ppo::eval::{episodes, summarise, Acting};
use excaval::ppo::excavator::{ExcavatorConfig, GoalRule, ObsKind, RewardMode};
use excaval::ppo::guided::{best_policy, run_guided, CloneSettings, GuidedConfig};
use excaval::ppo::procedure::EVAL_SEED;
use excaval::ppo::{Hyper, PolicyFile};

use crate::common::{excaval, scorer, succeeded};

fn config(runs: &std::path::Path) -> GuidedConfig {
    GuidedConfig {
        env: ExcavatorConfig {
            goal_rule: GoalRule::Gates,
            observation: ObsKind::Ghost,
            engine_speed: 1_133.0,
            max_steps: 100,
            ..ExcavatorConfig::default()
        },
        clone: CloneSettings {
            episodes: 1,
            action_noise: 0.2,
            epochs: 5,
            minibatch: 32,
            lr: 1e-3,
            std: 0.03,
            pace_std: None,
        },
        hyper: Hyper {
            envs: 2,
            rollout: 32,
            minibatches: 2,
            epochs: 2,
            critic_warmup: 1,
            anchor_kl: 0.009,
            learn_std: false,
            learn_obs_norm: false,
            ..Hyper::default()
        },
        seeds: 2,
        steps: 128,
        episodes: 2,
        threads: 2,
        runs: runs.to_path_buf(),
        scorer_fingerprint: Some(excaval::identity::sha256_hex(b"a manifest")),
    }
}

#[test]
fn both_rewards_are_fine_tuned_from_the_seeds_clone_and_the_best_dynamic_safety_is_kept() {
    let runs = tempfile::tempdir().expect("tmp");
    let c = config(runs.path());
    let scorer = scorer();
    let mut seen = Vec::new();
    let results = run_guided(&c, &scorer, |done, total| seen.push((done, total))).expect("runs");
    assert_eq!(seen, (1..=6).map(|d| (d, 6)).collect::<Vec<_>>());
    for r in &results {
        let clone_dir = runs.path().join(format!("clone-seed{}", r.seed));
        for (name, reward) in [
            ("task", RewardMode::Task),
            ("dynamic-safety", RewardMode::DynamicSafety),
        ] {
            let dir = runs.path().join(format!("{name}-seed{}", r.seed));
            let file = PolicyFile::load(&dir.join("policy.json")).expect("the run's policy");
            let env: ExcavatorConfig = serde_json::from_value(file.env.clone()).expect("env");
            assert_eq!((env.reward, env.observation), (reward, ObsKind::Ghost));
            assert_eq!((file.global_step, file.seed), (128, r.seed));
            let from = file.begun_from.clone().expect("begun from the clone");
            assert_eq!(from.dir, clone_dir.display().to_string());
            // σ and the observation statistics are the clone's.
            let clone = PolicyFile::load(&clone_dir.join("policy.json")).expect("clone");
            assert_eq!(file.log_std, clone.log_std);
            assert_eq!(file.obs_mean, clone.obs_mean);
        }
        // The figures are `ppo eval`'s for that policy.
        let file = PolicyFile::load(&r.dir.join("policy.json")).expect("the candidate");
        let env: ExcavatorConfig = serde_json::from_value(file.env.clone()).expect("env");
        let policy = file.policy().expect("policy");
        for (acting, n, figures) in [
            (Acting::Sampled, 2, &r.dynamic_safety.sampled),
            (Acting::Mean, 1, &r.dynamic_safety.mean),
        ] {
            let again = summarise(
                &episodes(Some(&policy), &env, Some(&scorer), acting, n, EVAL_SEED).expect("eval"),
            );
            assert_eq!(again, figures.summary, "{acting:?}");
        }
    }
    let (kept, file) = best_policy(&results).expect("a seed");
    let top = results
        .iter()
        .max_by(|a, b| {
            let own = |r: &&excaval::ppo::guided::GuidedSeed| r.dynamic_safety.sampled.own_return;
            own(a).total_cmp(&own(b))
        })
        .expect("two");
    assert_eq!(kept, top.seed);
    assert_eq!(
        file,
        PolicyFile::load(&top.dir.join("policy.json")).expect("candidate")
    );
}

#[test]
fn the_guided_procedure_refuses_an_observation_without_the_guide() {
    let runs = tempfile::tempdir().expect("tmp");
    let mut c = config(runs.path());
    c.env.observation = ObsKind::Goal;
    let err = run_guided(&c, &scorer(), |_, _| {}).expect_err("needs the guide");
    assert!(err.to_string().contains("--observation ghost"), "{err}");
    assert!(
        !runs.path().join("clone-seed1").exists(),
        "refused before any run"
    );
}

#[test]
fn ppo_guided_writes_its_report_the_kept_policy_and_its_onnx() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("policies/guided.json");
    let report = dir.path().join("docs/GUIDED.md");
    let runs = dir.path().join("runs");
    let o = excaval(&[
        "ppo",
        "guided",
        "--seeds",
        "1",
        "--steps",
        "64",
        "--envs",
        "2",
        "--rollout",
        "16",
        "--demonstrations",
        "1",
        "--critic-warmup",
        "0",
        "--goal-rule",
        "gates",
        "--observation",
        "ghost",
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
        "--report",
        report.to_str().expect("utf-8"),
    ]);
    succeeded(&o);
    let md = std::fs::read_to_string(&report).expect("the report");
    assert!(md.contains("dynamic+safety (kept)"), "{md}");
    assert!(
        md.contains("Generated by `excaval ppo guided --seeds 1"),
        "{md}"
    );
    assert!(md.contains(" --rollout 16"), "the command remakes it: {md}");
    for run in ["task-seed1", "dynamic-safety-seed1"] {
        let checkpoint: serde_json::Value = serde_json::from_slice(
            &std::fs::read(runs.join(run).join("checkpoint.json")).expect("checkpoint"),
        )
        .expect("it parses");
        assert_eq!(checkpoint["learner"]["hyper"]["rollout"], 16, "{run}");
    }
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(report.with_extension("json")).expect("json"))
            .expect("its figures parse");
    assert_eq!(json["kept_seed"], 1);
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

/// The committed guided policy (`make policy-guided`) drives as
/// docs/GUIDED.json says its kept seed did, by its mean action bit for bit:
/// the course completed with no infraction and the engine averages inside
/// the paper's expert ranges.
#[test]
fn the_committed_guided_policy_drives_as_its_report_says() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let file = PolicyFile::load(&root.join("models/policies/dynamic-safety-guided.json"))
        .expect("the committed guided policy");
    let report: serde_json::Value = serde_json::from_slice(
        &std::fs::read(root.join("docs/GUIDED.json")).expect("docs/GUIDED.json"),
    )
    .expect("it parses");
    let kept = report["kept_seed"].as_u64().expect("a kept seed");
    let seeds = report["results"].as_array().expect("results");
    let row = seeds
        .iter()
        .find(|r| r["seed"].as_u64() == Some(kept))
        .expect("the kept seed's row");
    assert_eq!(file.seed, kept);
    let env: ExcavatorConfig = serde_json::from_value(file.env.clone()).expect("env");
    let policy = file.policy().expect("policy");
    let mean = summarise(
        &episodes(
            Some(&policy),
            &env,
            Some(&scorer()),
            Acting::Mean,
            1,
            EVAL_SEED,
        )
        .expect("eval"),
    );
    let said = &row["dynamic_safety"]["mean"]["summary"];
    assert_eq!(serde_json::to_value(&mean).expect("json"), *said);
    assert_eq!((mean.completed, mean.infractions_total), (1.0, 0.0));
    let inside = |v: f64, (lo, hi): (f64, f64)| (lo..=hi).contains(&v);
    let ranges = excaval::ppo::guided::EXPERT_RANGES;
    assert!(inside(mean.torque_avg, ranges[0]), "{mean:?}");
    assert!(inside(mean.power_avg, ranges[1]), "{mean:?}");
    assert!(inside(mean.fuel_avg, ranges[2]), "{mean:?}");
}

/// Why the guided procedure cannot show §5's second condition, and what a
/// policy choosing its own pace would meet (docs/PPO.md, "The pacing
/// guide" item 7): in the committed guided policy's environment the
/// scripted expert at twice its pace earns more of the task reward from
/// the start at the learner's γ 0.999 and less of dynamic+safety, and
/// drives heavier — power out of the expert range. The guide fixes the pace
/// at the expert's, so neither fine-tuning can take that way.
#[test]
fn the_learned_reward_pays_the_experts_pace_where_the_task_reward_pays_haste() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let file = PolicyFile::load(&root.join("models/policies/dynamic-safety-guided.json"))
        .expect("the committed guided policy");
    let learned: ExcavatorConfig = serde_json::from_value(file.env.clone()).expect("env");
    assert_eq!(learned.reward, RewardMode::DynamicSafety);
    let task = ExcavatorConfig {
        reward: RewardMode::Task,
        ..learned.clone()
    };
    let scorer = scorer();
    let drive = |env: &ExcavatorConfig, acting| {
        episodes(None, env, Some(&scorer), acting, 1, EVAL_SEED).expect("eval")
    };
    let expert = Acting::Scripted(excaval::operators::Style::Smooth);
    let hasty = Acting::ScriptedAtPace(excaval::operators::Style::Smooth, 200);
    let value = |env: &ExcavatorConfig, acting| drive(env, acting)[0].discounted_return(0.999);
    let (learned_expert, learned_hasty) = (value(&learned, expert), value(&learned, hasty));
    assert!(
        learned_expert > learned_hasty,
        "dynamic+safety: expert {learned_expert:.1}, twice as fast {learned_hasty:.1}"
    );
    let (task_expert, task_hasty) = (value(&task, expert), value(&task, hasty));
    assert!(
        task_hasty > task_expert,
        "task: twice as fast {task_hasty:.1}, expert {task_expert:.1}"
    );
    let (e, h) = (
        summarise(&drive(&learned, expert)),
        summarise(&drive(&learned, hasty)),
    );
    assert_eq!((h.completed, h.infractions_total), (1.0, 0.0), "{h:?}");
    assert!(h.time < 0.6 * e.time, "{} s against {} s", h.time, e.time);
    assert!(h.torque_avg > e.torque_avg + 2.0, "{h:?} {e:?}");
    let power = excaval::ppo::guided::EXPERT_RANGES[1];
    assert!(
        e.power_avg <= power.1 && h.power_avg > power.1,
        "{h:?} {e:?}"
    );
    let dynamic = |s: &excaval::ppo::eval::EvalSummary| s.dynamic_score.expect("scored");
    assert!(dynamic(&h) < dynamic(&e) - 20.0, "{h:?} {e:?}");
}

/// `ppo eval --operator-pace` drives the scripted operator at that share
/// of its pace; it needs `--operator` and a pace of 10–1000 %.
#[test]
fn ppo_eval_drives_a_scripted_operator_at_another_pace() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let policy = root.join("models/policies/dynamic-safety-guided.json");
    let policy = policy.to_str().expect("utf-8");
    let run = |pace: &str| {
        let o = excaval(&[
            "ppo",
            "eval",
            policy,
            "--operator",
            "smooth",
            "--operator-pace",
            pace,
            "--episodes",
            "1",
            "--json",
        ]);
        succeeded(&o);
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
        v["mean"]["time"].as_f64().expect("a time")
    };
    let (own, faster) = (run("100"), run("300"));
    assert!(faster < 0.45 * own, "{faster} s at 300 % against {own} s");
    for bad in [
        vec!["--operator-pace", "200"],
        vec!["--operator", "smooth", "--operator-pace", "5"],
    ] {
        let mut args = vec!["ppo", "eval", policy, "--episodes", "1"];
        args.extend(bad.iter().copied());
        let o = excaval(&args);
        assert!(!o.status.success(), "{args:?} was accepted");
    }
}
