//! Warm starts and the KL anchor: a run begun from another's policy takes
//! its actor, refuses what it cannot go on from, and an anchor is refused
//! where there is nothing (or too little) to keep near.

use excaval::ppo::excavator::ObsKind;
use excaval::ppo::run::{load_checkpoint, warm_start_from, Start};
use excaval::ppo::{run, Hyper, Learner, TrainConfig};

use crate::ppo::{config, small_hyper};

/// A short fresh run to warm-start from.
fn source_run() -> tempfile::TempDir {
    let dir = tempfile::tempdir().expect("tmp");
    run(
        &config(dir.path(), small_hyper(), 128, 1),
        Start::Fresh,
        None,
        |_, _| {},
    )
    .expect("the source run trains");
    dir
}

#[test]
fn a_warm_started_run_takes_the_sources_policy_and_refuses_another_observation() {
    let src = source_run();
    let source = load_checkpoint(src.path()).expect("checkpoint");
    let (obs, act) = (
        source.learner.net.actor.inputs(),
        source.learner.net.actor.outputs(),
    );
    let w = Learner::warm_started(obs, act, small_hyper(), 2, &source.learner).expect("same shape");
    assert_eq!(w.net.actor, source.learner.net.actor);
    assert_eq!(w.net.log_std, source.learner.net.log_std);
    assert_eq!(w.obs_norm, source.learner.obs_norm);
    let fresh = Learner::new(obs, act, small_hyper(), 2);
    assert_eq!(w.net.critic, fresh.net.critic, "a fresh critic");
    assert_eq!(w.reward_scale, fresh.reward_scale, "fresh reward scaling");
    assert_eq!((w.updates_done, w.global_step), (0, 0));
    let wider = Hyper {
        hidden: vec![32, 32],
        ..small_hyper()
    };
    let err = Learner::warm_started(obs, act, wider, 2, &source.learner).expect_err("refused");
    assert!(err.to_string().contains("--warm-start"), "{err}");
    // Another reward weighting and seed, the same observation.
    let dir = tempfile::tempdir().expect("tmp");
    let mut warm = TrainConfig {
        seed: 2,
        total_steps: 64,
        ..config(dir.path(), small_hyper(), 64, 1)
    };
    warm.env.weights = [2.0, 0.0, 0.0];
    let outcome = run(
        &warm,
        warm_start_from(src.path()).expect("source"),
        None,
        |_, _| {},
    )
    .expect("warm-starts");
    assert_eq!(outcome.learner.updates_done, 1, "its own schedule");
    assert_eq!(outcome.learner.global_step, 64, "its own step count");
    assert!(
        outcome.learner.obs_norm.rms.count > source.learner.obs_norm.rms.count,
        "the source's observation statistics, updated on"
    );
    let mut other = warm.clone();
    other.env.observation = match warm.env.observation {
        ObsKind::Paper => ObsKind::Goal,
        ObsKind::Goal | ObsKind::Ghost => ObsKind::Paper,
    };
    let err = run(
        &other,
        warm_start_from(src.path()).expect("source"),
        None,
        |_, _| {},
    )
    .expect_err("refused");
    assert!(err.to_string().contains("--warm-start"), "{err}");
}

#[test]
fn an_anchor_without_a_warm_start_is_refused_before_training() {
    let dir = tempfile::tempdir().expect("tmp");
    let hyper = Hyper {
        anchor_kl: 1.0,
        ..small_hyper()
    };
    let err = run(
        &config(dir.path(), hyper, 128, 1),
        Start::Fresh,
        None,
        |_, _| {},
    )
    .expect_err("refused");
    assert!(err.to_string().contains("warm start"), "{err}");
    assert!(!dir.path().join("log.csv").exists(), "nothing trained");
}

#[test]
fn an_anchor_on_more_actions_than_the_environment_has_is_refused_before_training() {
    let source = source_run();
    for (actions, refused) in [(Some(5), true), (Some(0), true), (Some(4), false)] {
        let out = tempfile::tempdir().expect("tmp");
        let hyper = Hyper {
            anchor_kl: 1.0,
            anchor_actions: actions,
            ..small_hyper()
        };
        let result = run(
            &config(out.path(), hyper, 128, 1),
            warm_start_from(source.path()).expect("source"),
            None,
            |_, _| {},
        );
        assert_eq!(result.is_err(), refused, "{actions:?}: {result:?}");
        if refused {
            assert!(!out.path().join("log.csv").exists(), "nothing trained");
        }
    }
}
