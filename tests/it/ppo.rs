//! Offline PPO in the simulator: a short run must learn the task, runs are
//! functions of their seed, checkpoints resume, the learned rewards come
//! from the live scorer, and the command line trains and evaluates.

use excaval::ppo::eval::{episodes, summarise, Acting};
use excaval::ppo::excavator::{ExcavatorConfig, RewardMode};
use excaval::ppo::run::{load_checkpoint, warm_start_from, Start};
use excaval::ppo::{run, Hyper, PolicyFile, TrainConfig};

use crate::common::{excaval, scorer, succeeded};

/// A 30-s episode of the default course.
fn short_env(reward: RewardMode) -> ExcavatorConfig {
    ExcavatorConfig {
        reward,
        max_steps: 300,
        ..ExcavatorConfig::default()
    }
}

pub(crate) fn config(
    out: &std::path::Path,
    hyper: Hyper,
    steps: u64,
    threads: usize,
) -> TrainConfig {
    TrainConfig {
        env: short_env(RewardMode::Task),
        hyper,
        seed: 1,
        total_steps: steps,
        threads,
        out: out.to_path_buf(),
        checkpoint_every: 1,
        scorer_fingerprint: None,
    }
}

pub(crate) fn small_hyper() -> Hyper {
    Hyper {
        envs: 2,
        rollout: 32,
        minibatches: 2,
        epochs: 2,
        ..Hyper::default()
    }
}

#[test]
fn a_short_ppo_run_beats_a_random_policy_on_the_task() {
    let dir = tempfile::tempdir().expect("tmp");
    // 20 updates of 8 × 256 steps: about 20 s on two cores.
    let outcome = run(
        &config(dir.path(), Hyper::default(), 40_960, 2),
        Start::Fresh,
        None,
        |_, _| {},
    )
    .expect("trains");
    assert_eq!(outcome.learner.updates_done, 20);
    let file = PolicyFile::load(&dir.path().join("policy.json")).expect("policy file");
    let policy = file.policy().expect("policy");
    let env = short_env(RewardMode::Task);
    let trained =
        summarise(&episodes(Some(&policy), &env, None, Acting::Sampled, 3, 7).expect("eval"));
    let random = summarise(&episodes(None, &env, None, Acting::Random, 3, 7).expect("eval"));
    println!(
        "task return: trained {:.1}, random {:.1}; goals {} vs {}",
        trained.returns[0], random.returns[0], trained.goals, random.goals
    );
    // Since the course of ten paths the first goal lies ~3 m from where
    // the bucket starts, so a random policy that stays about there earns
    // most of R_G (return 210 of 300) and the return alone no longer
    // separates learning from standing still (20,480 steps: 224 vs 210).
    // The measure is the goals: measured at this seed 1 vs 0 on three
    // episodes (return 231 vs 210); the margin asks for more goals.
    assert!(
        trained.goals > random.goals,
        "goals: trained {}, random {}",
        trained.goals,
        random.goals
    );
    assert!(
        trained.returns[0] > random.returns[0],
        "task return: trained {:.1}, random {:.1}",
        trained.returns[0],
        random.returns[0]
    );
}

#[test]
fn ppo_runs_are_bit_identical_for_a_seed_whatever_the_threads() {
    let (a, b) = (
        tempfile::tempdir().expect("tmp"),
        tempfile::tempdir().expect("tmp"),
    );
    run(
        &config(a.path(), small_hyper(), 128, 1),
        Start::Fresh,
        None,
        |_, _| {},
    )
    .expect("trains");
    run(
        &config(b.path(), small_hyper(), 128, 2),
        Start::Fresh,
        None,
        |_, _| {},
    )
    .expect("trains");
    let read = |d: &tempfile::TempDir| {
        std::fs::read_to_string(d.path().join("policy.json")).expect("policy")
    };
    assert_eq!(read(&a), read(&b));
}

#[test]
fn a_resumed_run_goes_on_from_its_checkpoint_and_refuses_other_settings() {
    let dir = tempfile::tempdir().expect("tmp");
    let first = config(dir.path(), small_hyper(), 128, 2);
    run(&first, Start::Fresh, None, |_, _| {}).expect("trains");
    let checkpoint = load_checkpoint(dir.path()).expect("checkpoint");
    assert_eq!(checkpoint.learner.updates_done, 2);
    let longer = TrainConfig {
        total_steps: 256,
        ..first.clone()
    };
    let outcome = run(
        &longer,
        Start::Resume(Box::new(checkpoint.clone())),
        None,
        |_, _| {},
    )
    .expect("resumes");
    assert_eq!(outcome.learner.updates_done, 4);
    assert_eq!(outcome.logs.first().map(|l| l.update), Some(3));
    let log = std::fs::read_to_string(dir.path().join("log.csv")).expect("log");
    assert_eq!(log.lines().count(), 5, "a header and four updates:\n{log}");
    let other = TrainConfig {
        hyper: Hyper {
            epochs: 3,
            ..small_hyper()
        },
        ..longer
    };
    let err =
        run(&other, Start::Resume(Box::new(checkpoint)), None, |_, _| {}).expect_err("refused");
    assert!(err.to_string().contains("--resume"), "{err}");
}

#[test]
fn a_trained_policy_records_its_scorer_and_source_and_keeps_them_when_resumed() {
    let src = tempfile::tempdir().expect("tmp");
    run(
        &config(src.path(), small_hyper(), 64, 1),
        Start::Fresh,
        None,
        |_, _| {},
    )
    .expect("trains");
    let bytes = std::fs::read(src.path().join("checkpoint.json")).expect("checkpoint");
    let hex = excaval::identity::sha256_hex(&bytes);
    let fresh = PolicyFile::load(&src.path().join("policy.json")).expect("policy");
    assert_eq!(fresh.begun_from, None, "a run from scratch names no source");
    assert_eq!(fresh.scorer_fingerprint, None, "trained with no scorer");
    let dir = tempfile::tempdir().expect("tmp");
    // The fingerprint `ppo train` takes of the manifest it loaded.
    let fingerprint = excaval::identity::sha256_hex(b"a scorer manifest");
    let warm = TrainConfig {
        seed: 2,
        scorer_fingerprint: Some(fingerprint.clone()),
        ..config(dir.path(), small_hyper(), 64, 1)
    };
    let start = warm_start_from(src.path()).expect("source");
    run(&warm, start, None, |_, _| {}).expect("warm-starts");
    let policy = PolicyFile::load(&dir.path().join("policy.json")).expect("policy");
    assert_eq!(
        policy.scorer_fingerprint.as_deref(),
        Some(fingerprint.as_str()),
        "the policy names the scorer it trained with"
    );
    let from = policy.begun_from.clone().expect("the source is recorded");
    assert_eq!(
        from.checkpoint_sha256, hex,
        "the source's checkpoint as read"
    );
    assert_eq!(
        (from.reward.as_str(), from.seed, from.global_step),
        ("task", 1, 64)
    );
    assert_eq!(from.begun_from, None);
    // Resumed to more steps, the run still says where it began.
    let longer = TrainConfig {
        total_steps: 128,
        ..warm.clone()
    };
    let resumed = load_checkpoint(dir.path()).expect("checkpoint");
    run(&longer, Start::Resume(Box::new(resumed)), None, |_, _| {}).expect("resumes");
    let again = PolicyFile::load(&dir.path().join("policy.json")).expect("policy");
    assert_eq!(again.global_step, 128);
    assert_eq!(again.begun_from, Some(from.clone()));
    // A third generation names the chain.
    let third = tempfile::tempdir().expect("tmp");
    let start = warm_start_from(dir.path()).expect("source");
    run(
        &config(third.path(), small_hyper(), 64, 1),
        start,
        None,
        |_, _| {},
    )
    .expect("warm-starts");
    let chain = PolicyFile::load(&third.path().join("policy.json")).expect("policy");
    let first = chain.begun_from.expect("source");
    assert_eq!(first.global_step, 128);
    assert_eq!(
        first.scorer_fingerprint.as_deref(),
        Some(fingerprint.as_str()),
        "and the source's scorer"
    );
    assert_eq!(first.begun_from.as_deref(), Some(&from));
}

#[test]
fn a_run_refuses_an_initial_sigma_that_is_not_a_positive_number() {
    let dir = tempfile::tempdir().expect("tmp");
    for bad in [0.0, -0.5, f64::NAN, f64::INFINITY] {
        let c = config(
            dir.path(),
            Hyper {
                init_std: bad,
                ..small_hyper()
            },
            128,
            1,
        );
        let err = run(&c, Start::Fresh, None, |_, _| {}).expect_err("refused");
        assert!(err.to_string().contains("initial σ"), "{bad}: {err}");
    }
    assert!(
        !dir.path().join("checkpoint.json").exists(),
        "nothing written"
    );
}

#[test]
fn the_learned_rewards_come_from_the_live_scorer_and_need_it() {
    let env = ExcavatorConfig {
        learned: excaval::ppo::excavator::LearnedReward::Display,
        ..short_env(RewardMode::DynamicSafety)
    };
    let err = excaval::ppo::excavator::ExcavatorEnv::new(env.clone(), None)
        .err()
        .expect("refused without models");
    assert!(err.to_string().contains("scorer"), "{err}");
    let scorer = scorer();
    let reports = episodes(None, &env, Some(&scorer), Acting::Random, 1, 3).expect("eval");
    let r = &reports[0];
    // Every step carries a held scorer point: R_S of a clean start is 1 a
    // step until something is hit.
    assert!(
        r.dynamic_score.is_some() && r.safety_score.is_some(),
        "{r:?}"
    );
    assert!(
        r.returns[2] > 0.0 && r.returns[2] <= r.steps as f64,
        "{r:?}"
    );
    assert!(
        r.returns[1] >= 0.0 && r.returns[1] <= r.steps as f64,
        "{r:?}"
    );
}

#[test]
fn ppo_train_and_eval_on_the_command_line() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().to_str().expect("utf-8 path");
    let o = excaval(&[
        "ppo",
        "train",
        "--reward",
        "safety",
        "--steps",
        "128",
        "--envs",
        "2",
        "--rollout",
        "32",
        "--minibatches",
        "2",
        "--epochs",
        "1",
        "--max-steps",
        "40",
        "--out",
        out,
    ]);
    succeeded(&o);
    let log = std::fs::read_to_string(dir.path().join("log.csv")).expect("log");
    let header = log.lines().next().expect("header");
    for col in [
        "return_task",
        "return_safety",
        "approx_kl",
        "clip_frac",
        "explained_variance",
        "steps_per_s",
    ] {
        assert!(header.split(',').any(|c| c == col), "{col} in {header}");
    }
    assert!(
        dir.path().join("policy.onnx").is_file(),
        "the run exports its policy as ONNX"
    );
    let policy = dir.path().join("policy.json");
    let o = excaval(&[
        "ppo",
        "eval",
        policy.to_str().expect("utf-8"),
        "--episodes",
        "2",
        "--json",
    ]);
    succeeded(&o);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    assert_eq!(v["episodes"].as_array().map(Vec::len), Some(2));
    for key in [
        "torque_avg",
        "power_avg",
        "fuel_avg",
        "infractions_total",
        "goals",
        "rubric",
        "safety_score",
    ] {
        assert!(v["mean"][key].is_number(), "{key}: {}", v["mean"]);
    }
    // A policy file that does not parse is refused with its name.
    std::fs::write(&policy, "{\"format\": 1}").expect("write");
    let o = excaval(&["ppo", "eval", policy.to_str().expect("utf-8")]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("policy.json"));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_policy_drives_a_live_session_over_the_protocol_and_ends_it() {
    use excaval::scripted_clients::{self, DriveConfig};
    // An untrained policy with a 2-s episode: the machinery, not the skill.
    let learner = excaval::ppo::Learner::new(19, 4, small_hyper(), 3);
    let env = ExcavatorConfig {
        max_steps: 20,
        engine_speed: 1_356.0,
        ..ExcavatorConfig::default()
    };
    let file = PolicyFile::from_learner(&learner, serde_json::to_value(&env).expect("json"));
    let t = crate::common::start_server().await;
    let cfg = DriveConfig {
        url: t.ws(),
        style: excaval::operators::Style::Smooth,
        sessions: 1,
        seed: 1,
        timeout: std::time::Duration::from_secs(60),
        trainee: None,
        credential: None,
        policy: Some(std::sync::Arc::new(file)),
    };
    let done = scripted_clients::run(&cfg).await.expect("driven");
    let s = &done[0];
    assert_eq!(s.policy_goals, Some(0));
    assert_ne!(s.status, "completed", "{s:?}");
    // It waited for the engine at its dial setting, then acted 20 times at
    // 10 Hz and ended the session: a few seconds of simulated time.
    let seconds = s.steps as f64 / 60.0;
    assert!((2.0..15.0).contains(&seconds), "{seconds} s");
    t.server_flush().await;
    let (status, body) = crate::common::get(
        &t.url(&format!("/api/sessions/{}", s.session_id)),
        Some(crate::common::TOKEN),
    )
    .await;
    assert_eq!(status, 200, "{body}");
    let report: serde_json::Value = serde_json::from_str(&body).expect("json");
    let rpm = report["series"]["Engine RPM (%)"]
        .as_array()
        .and_then(|v| v.last())
        .and_then(|v| v.as_f64());
    assert!(
        rpm.is_some_and(|r| (r - 1_356.0).abs() < 60.0),
        "engine at the policy's setting: {rpm:?}"
    );
}

#[test]
fn table5_trains_every_mode_and_reports_it_beside_the_paper() {
    use excaval::ppo::table5::{curves_svg, markdown, run_table5, Table5Config, MODES};
    let dir = tempfile::tempdir().expect("tmp");
    let config = Table5Config {
        modes: MODES.to_vec(),
        seeds: 2,
        steps: 128,
        episodes: 1,
        env: ExcavatorConfig {
            max_steps: 40,
            ..ExcavatorConfig::default()
        },
        hyper: small_hyper(),
        threads: 2,
        runs: dir.path().to_path_buf(),
        scorer_fingerprint: None,
    };
    let scorer = scorer();
    let mut seen = Vec::new();
    let results =
        run_table5(&config, &scorer, |done, total| seen.push((done, total))).expect("runs");
    assert_eq!(seen.last(), Some(&(8, 8)));
    assert_eq!(results.len(), 4);
    assert!(results
        .iter()
        .all(|r| r.seeds.len() == 2 && r.curves.len() == 2));
    // Each run left its folder with a policy.
    assert!(dir
        .path()
        .join("dynamic-safety-seed2")
        .join("policy.json")
        .is_file());
    let md = markdown(
        &results,
        &config,
        "excaval ppo table5 …",
        1.0,
        "table5/curves.svg",
    );
    for needle in [
        "| Avg. torque (%) | 24–34 |",
        "[51.73]",
        "[46.44]",
        "± ",
        "dynamic+safety",
    ] {
        assert!(md.contains(needle), "{needle} in\n{md}");
    }
    let svg = curves_svg(&results);
    assert!(
        svg.starts_with("<svg") && svg.contains("dynamic+safety"),
        "{svg}"
    );
}

#[test]
fn the_committed_policy_loads_runs_and_its_onnx_is_its_export() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("models/policies");
    let file =
        PolicyFile::load(&dir.join("dynamic-safety.json")).expect("the committed policy loads");
    let env: ExcavatorConfig = serde_json::from_value(file.env.clone()).expect("its environment");
    assert_eq!(env.reward, RewardMode::DynamicSafety);
    let onnx = std::fs::read(dir.join("dynamic-safety.onnx")).expect("its ONNX");
    assert_eq!(
        onnx,
        excaval::ppo::onnx::policy_onnx(&file).expect("export"),
        "regenerate: excaval ppo export models/policies/dynamic-safety.json --out models/policies/dynamic-safety.onnx"
    );
    let policy = file.policy().expect("policy");
    let scorer = scorer();
    let r =
        &episodes(Some(&policy), &env, Some(&scorer), Acting::Mean, 1, 0).expect("an episode")[0];
    // What docs/PPO.md says of it: the course completed, no infraction.
    assert_eq!((r.goals, r.goals_total), (10, 10), "{r:?}");
    assert!(r.steps < env.max_steps, "{r:?}");
    assert_eq!(r.infractions_total, 0.0, "{r:?}");
}

/// Table 5 and the committed policy are the committed scorer's: when the
/// models change, they are regenerated (the issue asks Table 5 on the
/// scorer the scorer issue settles on).
#[test]
fn the_committed_table5_was_made_with_the_committed_scorer() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let ours = committed_scorer_fingerprint();
    let table: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(root.join("docs/TABLE5.json")).expect("TABLE5.json"),
    )
    .expect("json");
    assert_eq!(
        table["scorer_fingerprint"].as_str(),
        Some(ours.as_str()),
        "the models changed since Table 5 was made: run `{}` (about 8 min), and retrain the \
         committed dynamic+safety policy by the procedure docs/PPO.md gives (its \"The committed \
         policy\")",
        table["command"].as_str().unwrap_or("excaval ppo table5 …")
    );
}

/// The committed policy is retrained whenever the models change, as Table 5
/// is: session 29 retrained the models and left in place a policy trained
/// on session 13's scorer, which no test caught.
#[test]
fn the_committed_policy_was_trained_with_the_committed_scorer() {
    // `make policy` and `make policy-guided` redo them.
    for name in ["dynamic-safety", "dynamic-safety-guided"] {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join(format!("models/policies/{name}.json"));
        let file = PolicyFile::load(&path).expect("the committed policy loads");
        assert_eq!(
            file.scorer_fingerprint.as_deref(),
            Some(committed_scorer_fingerprint().as_str()),
            "the models changed since {name} was trained: retrain it by the procedure \
             docs/PPO.md gives (\"The committed policy\", \"The pacing guide\")"
        );
    }
}

/// SHA-256 (hex) of the committed scorer's manifest, as `ppo train` records it.
fn committed_scorer_fingerprint() -> String {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let manifest = std::fs::read(root.join("models/manifest.json")).expect("manifest");
    excaval::identity::sha256_hex(&manifest)
}

/// The paper's goal rule counts a goal when the teeth come within a metre of
/// the gate's centre from any side, so a policy can "reach" goals without
/// passing a gate (measured: 10 of 10 in 7 s with 2 gates passed). Under
/// the `gates` rule a goal is the session's own gate passed: driven by the
/// scripted expert, the episode's goals are the session's gates, each pays
/// the bonus once, and the observation aims at the session's next gate.
#[test]
fn the_gates_goal_rule_counts_the_sessions_own_gates_and_pays_each_once() {
    use excaval::operators::{Observation, ScriptedOperator, Style};
    use excaval::ppo::env::Env;
    use excaval::ppo::excavator::{ExcavatorEnv, GoalRule, ObsKind};

    let config = ExcavatorConfig {
        goal_rule: GoalRule::Gates,
        goal_bonus: 5.0,
        observation: ObsKind::Goal,
        max_steps: 900,
        ..ExcavatorConfig::default()
    };
    let mut env = ExcavatorEnv::new(config, None).expect("env");
    env.reset(0).expect("reset");
    let mut operator = ScriptedOperator::new(Style::Smooth, env.sim().course());
    let mut bonuses = 0;
    for _ in 0..900 {
        // One decision per action, at the action's period (0.1 s).
        let sp = operator.act(&Observation::of(env.sim()), 0.1);
        let t = env
            .step(&[sp.swing, sp.boom, sp.stick, sp.bucket])
            .expect("step");
        // R_G without a bonus is at most 1.
        bonuses += usize::from(t.parts[0] > 1.0);
        if t.terminated || t.truncated {
            break;
        }
    }
    let report = env.report();
    assert!(report.goals >= 2, "the expert passed gates: {report:?}");
    assert_eq!(report.goals as f64, report.gates_passed, "goals are gates");
    assert_eq!(bonuses, report.goals, "one bonus per gate");
}
