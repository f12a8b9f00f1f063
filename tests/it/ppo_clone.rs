//! Behaviour cloning (`ppo::clone`, `excaval ppo clone`): the clone's loss
//! falls, its folder is a run folder a warm start reads, a clone is a
//! function of its seed, and a clone that sees the pacing guide drives as
//! its operator does.

use excaval::operators::Style;
use excaval::ppo::clone::{clone_operator, CloneConfig, CloneSettings};
use excaval::ppo::eval::{episodes, Acting};
use excaval::ppo::excavator::{ExcavatorConfig, GoalRule, ObsKind};
use excaval::ppo::run::{warm_start_from, TrainConfig};
use excaval::ppo::{run, Hyper, PolicyFile};

fn clone_config(out: &std::path::Path) -> CloneConfig {
    CloneConfig {
        env: ExcavatorConfig {
            max_steps: 300,
            ..ExcavatorConfig::default()
        },
        operator: Style::Smooth,
        fit: CloneSettings {
            episodes: 2,
            epochs: 30,
            minibatch: 64,
            ..CloneSettings::default()
        },
        hyper: Hyper::default(),
        seed: 1,
        out: out.to_path_buf(),
    }
}

#[test]
fn a_clone_fits_its_operator_and_its_folder_warm_starts_a_run() {
    let dir = tempfile::tempdir().expect("tmp");
    let outcome = clone_operator(&clone_config(dir.path())).expect("clones");
    assert!(outcome.pairs > 100, "{} pairs", outcome.pairs);
    let (first, last) = (outcome.losses[0], outcome.losses[outcome.losses.len() - 1]);
    assert!(last < 0.5 * first, "loss {first} → {last}");
    let file = PolicyFile::load(&dir.path().join("policy.json")).expect("the clone's policy");
    assert!(file.log_std.iter().all(|l| (l - 0.1f64.ln()).abs() < 1e-12));
    let onnx = std::fs::read(dir.path().join("policy.onnx")).expect("its ONNX");
    assert_eq!(
        onnx,
        excaval::ppo::onnx::policy_onnx(&file).expect("export")
    );
    let csv = std::fs::read_to_string(dir.path().join("clone.csv")).expect("the loss log");
    assert_eq!(csv.lines().count(), 1 + outcome.losses.len());
    // A run begun from it starts from the clone's actor and σ.
    let next = tempfile::tempdir().expect("tmp");
    let start = warm_start_from(dir.path()).expect("a warm start's source");
    let config = TrainConfig {
        env: clone_config(dir.path()).env,
        hyper: Hyper {
            envs: 2,
            rollout: 32,
            minibatches: 2,
            epochs: 1,
            ..Hyper::default()
        },
        seed: 2,
        total_steps: 64,
        threads: 1,
        out: next.path().to_path_buf(),
        checkpoint_every: 1,
        scorer_fingerprint: None,
    };
    run(&config, start, None, |_, _| {}).expect("warm-starts");
    let begun = PolicyFile::load(&next.path().join("policy.json")).expect("policy");
    let from = begun.begun_from.expect("the clone is its source");
    assert_eq!((from.global_step, from.seed), (0, 1));
    // It explores with the clone's σ, moved by one update at most a little.
    assert!(
        begun.log_std.iter().all(|l| (l - 0.1f64.ln()).abs() < 0.01),
        "{:?}",
        begun.log_std
    );
}

#[test]
fn a_clone_is_a_function_of_its_seed() {
    let (a, b) = (
        tempfile::tempdir().expect("tmp"),
        tempfile::tempdir().expect("tmp"),
    );
    clone_operator(&clone_config(a.path())).expect("clones");
    clone_operator(&clone_config(b.path())).expect("clones");
    let read = |d: &std::path::Path| std::fs::read(d.join("policy.json")).expect("policy");
    assert_eq!(read(a.path()), read(b.path()));
}

/// A clone of `smooth` fitted on two demonstrations of the first 120 s, in
/// the committed policy's environment but for the observation.
fn first_two_minutes(observation: ObsKind, out: &std::path::Path) -> CloneConfig {
    CloneConfig {
        env: ExcavatorConfig {
            goal_rule: GoalRule::Gates,
            engine_speed: 1_133.0,
            max_steps: 1_200,
            observation,
            ..ExcavatorConfig::default()
        },
        fit: CloneSettings {
            episodes: 2,
            epochs: 100,
            minibatch: 256,
            ..CloneSettings::default()
        },
        ..clone_config(out)
    }
}

/// Gates an episode driven by `acting` passes.
fn gates(policy: Option<&excaval::ppo::Policy>, c: &CloneConfig, acting: Acting) -> usize {
    let reports = episodes(policy, &c.env, None, acting, 1, 0).expect("an episode");
    reports[0].goals
}

#[test]
fn a_clone_that_sees_the_pacing_guide_keeps_the_experts_pace_where_the_goal_alone_stalls() {
    // The guide's clone drives as far as its operator in the first two
    // minutes with its mean action; given the next gate alone, the clone's
    // mean stops after the first arc, where the lift over the poles begins
    // from rest inside the valves' dead band (docs/PPO.md, "The pacing
    // guide"; measured 5 and 2 gates of smooth's 5).
    let (g, n) = (
        tempfile::tempdir().expect("tmp"),
        tempfile::tempdir().expect("tmp"),
    );
    let guided = first_two_minutes(ObsKind::Ghost, g.path());
    clone_operator(&guided).expect("clones");
    let policy = PolicyFile::load(&g.path().join("policy.json"))
        .and_then(|f| f.policy())
        .expect("the clone");
    let expert = gates(None, &guided, Acting::Scripted(Style::Smooth));
    assert!(expert >= 4, "smooth passes {expert} gates in 120 s");
    assert_eq!(gates(Some(&policy), &guided, Acting::Mean), expert);
    let alone = first_two_minutes(ObsKind::Goal, n.path());
    clone_operator(&alone).expect("clones");
    let policy = PolicyFile::load(&n.path().join("policy.json"))
        .and_then(|f| f.policy())
        .expect("the clone");
    assert!(gates(Some(&policy), &alone, Acting::Mean) < expert);
}

#[test]
fn only_the_expert_is_cloned_with_the_pacing_guide() {
    let dir = tempfile::tempdir().expect("tmp");
    let c = CloneConfig {
        operator: Style::Aggressive,
        ..first_two_minutes(ObsKind::Ghost, dir.path())
    };
    let err = clone_operator(&c).expect_err("the guide shows smooth's carrot");
    assert!(err.to_string().contains("ghost"), "{err}");
}

/// With the guide's pace action the clone has five actions, learns the
/// expert's pace (a label of 0) and gives the pace its own σ when asked;
/// a pace σ without the pace action is refused before any demonstration.
#[test]
fn a_clone_of_the_paced_guide_keeps_the_experts_pace_with_a_sigma_of_its_own() {
    let dir = tempfile::tempdir().expect("tmp");
    let paced = CloneConfig {
        env: ExcavatorConfig {
            goal_rule: GoalRule::Gates,
            observation: ObsKind::Ghost,
            guide_pace: true,
            engine_speed: 1_133.0,
            max_steps: 300,
            ..ExcavatorConfig::default()
        },
        fit: CloneSettings {
            episodes: 2,
            epochs: 30,
            minibatch: 64,
            std: 0.03,
            pace_std: Some(0.3),
            ..CloneSettings::default()
        },
        ..clone_config(dir.path())
    };
    clone_operator(&paced).expect("clones");
    let file = PolicyFile::load(&dir.path().join("policy.json")).expect("the clone's policy");
    assert_eq!(file.act_dim, 5);
    let sigma: Vec<f64> = file.log_std.iter().map(|l| l.exp()).collect();
    for (k, s) in sigma.iter().enumerate() {
        let want = if k == 4 { 0.3 } else { 0.03 };
        assert!((s - want).abs() < 1e-12, "σ {sigma:?}");
    }
    let policy = file.policy().expect("policy");
    let obs = vec![0.0; 25];
    assert!(policy.act(&obs)[4].abs() < 0.1, "{:?}", policy.act(&obs));
    let unpaced = CloneConfig {
        env: ExcavatorConfig {
            guide_pace: false,
            ..paced.env.clone()
        },
        ..paced
    };
    let err = clone_operator(&unpaced).expect_err("a pace σ needs the pace");
    assert!(err.to_string().contains("pace"), "{err}");
}
