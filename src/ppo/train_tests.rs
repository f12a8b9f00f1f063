//! Tests of the PPO learner on the point-reaching toy task (`train.rs`).

use super::*;
use crate::ppo::env::PointReach;

/// Mean final distance of `episodes` deterministic episodes.
fn final_distance(learner: Option<&Learner>, episodes: u64) -> f64 {
    let mut total = 0.0;
    for k in 0..episodes {
        let mut env = PointReach::new(30);
        let mut obs = env.reset(10_000 + k).expect("reset");
        loop {
            let a = match learner {
                Some(l) => l.policy().act(&obs),
                None => vec![0.0, 0.0],
            };
            let t = env.step(&a).expect("step");
            obs = t.obs;
            if t.truncated {
                break;
            }
        }
        total += env.distance();
    }
    total / episodes as f64
}

fn toy_hyper() -> Hyper {
    Hyper {
        envs: 4,
        rollout: 128,
        minibatches: 8,
        epochs: 10,
        ..Hyper::default()
    }
}

#[test]
fn ppo_solves_the_point_reaching_toy_task() {
    let hyper = toy_hyper();
    let mut learner = Learner::new(4, 2, hyper.clone(), 5);
    let mut envs =
        VecEnv::new((0..hyper.envs).map(|_| PointReach::new(30)).collect(), 2).expect("threads");
    let updates = 60;
    let mut state = learner.start(&mut envs).expect("start");
    let logs = learner
        .train(&mut envs, &mut state, updates, updates, |_| {})
        .expect("train");
    let before = final_distance(None, 50);
    let after = final_distance(Some(&learner), 50);
    let first = logs
        .iter()
        .find_map(|l| l.episodic_return)
        .expect("episodes");
    let last = logs
        .iter()
        .rev()
        .find_map(|l| l.episodic_return)
        .expect("episodes");
    eprintln!("final distance {before:.3} -> {after:.3}; return {first:.2} -> {last:.2}");
    assert!(
        after < 0.1,
        "final distance {after} (standing still: {before})"
    );
    assert!(last > first);
}

#[test]
fn the_initial_sigma_is_the_hyperparameters_and_cleanrls_by_default() {
    let fresh = |std| {
        let hyper = Hyper {
            init_std: std,
            ..toy_hyper()
        };
        Learner::new(4, 2, hyper, 5).net.log_std
    };
    assert!(fresh(1.0).iter().all(|&l| l == 0.0), "CleanRL's log σ = 0");
    for l in fresh(0.5).iter() {
        assert!((l.exp() - 0.5).abs() < 1e-15, "{l}");
    }
}

/// `updates` updates of the toy task from a fresh learner (seed 5),
/// anchored to its starting actor when `hyper.anchor_kl` > 0.
fn toy_run(hyper: Hyper, updates: usize) -> (Learner, Learner) {
    let mut before = Learner::new(4, 2, hyper.clone(), 5);
    before.anchor = (hyper.anchor_kl > 0.0).then(|| before.net.actor.clone());
    let mut learner = before.clone();
    let mut envs =
        VecEnv::new((0..hyper.envs).map(|_| PointReach::new(30)).collect(), 1).expect("threads");
    let mut state = learner.start(&mut envs).expect("start");
    learner
        .train(&mut envs, &mut state, updates, 10, |_| {})
        .expect("train");
    (before, learner)
}

#[test]
fn a_critic_warmup_keeps_the_policy_still_and_then_lets_it_learn() {
    let hyper = Hyper {
        critic_warmup: 2,
        ..toy_hyper()
    };
    let (before, warm) = toy_run(hyper.clone(), 2);
    assert_eq!(warm.net.actor, before.net.actor, "the actor moved");
    assert_eq!(warm.net.log_std, before.net.log_std, "log σ moved");
    assert_eq!(warm.adam_actor.t, 0, "the actor's optimiser stepped");
    assert_ne!(warm.net.critic, before.net.critic, "the critic did not fit");
    let (_, on) = toy_run(hyper, 3);
    assert_ne!(
        on.net.actor, before.net.actor,
        "update 3 kept the actor still"
    );
    assert!(on.adam_actor.t > 0);
}

#[test]
fn a_fixed_sigma_stays_bit_for_bit_while_the_actor_learns() {
    let hyper = Hyper {
        learn_std: false,
        init_std: 0.3,
        ..toy_hyper()
    };
    let (before, after) = toy_run(hyper, 3);
    assert_eq!(after.net.log_std, before.net.log_std);
    assert_ne!(after.net.actor, before.net.actor);
    let (_, learnt) = toy_run(
        Hyper {
            init_std: 0.3,
            ..toy_hyper()
        },
        3,
    );
    assert_ne!(
        learnt.net.log_std, before.net.log_std,
        "σ is learnt by default"
    );
}

#[test]
fn fixed_observation_statistics_stay_bit_for_bit() {
    let hyper = Hyper {
        learn_obs_norm: false,
        ..toy_hyper()
    };
    let (before, after) = toy_run(hyper, 2);
    assert_eq!(after.obs_norm, before.obs_norm);
    let (_, learnt) = toy_run(toy_hyper(), 2);
    assert_ne!(learnt.obs_norm, before.obs_norm, "learnt by default");
}

#[test]
fn an_anchor_keeps_the_actor_nearer_its_reference() {
    // The same toy run from the same start, with and without a strong
    // penalty to the starting actor: the penalised actor ends nearer.
    let drift = |anchor_kl: f64| {
        let hyper = Hyper {
            anchor_kl,
            ..toy_hyper()
        };
        let (start, learner) = toy_run(hyper, 3);
        assert_eq!(
            learner.anchor.is_some(),
            anchor_kl > 0.0,
            "the anchor is kept"
        );
        let (a, b) = (learner.net.actor.params(), start.net.actor.params());
        a.iter()
            .zip(&b)
            .flat_map(|(p, q)| p.iter().zip(q.iter()).map(|(x, y)| (x - y) * (x - y)))
            .sum::<f64>()
    };
    let (free, anchored) = (drift(0.0), drift(50.0));
    assert!(
        anchored < 0.5 * free,
        "drift {anchored} anchored, {free} free"
    );
}

#[test]
fn an_anchor_on_the_first_action_leaves_the_second_to_the_reward() {
    // As the guide's pace under an anchor on the setpoints: the toy's
    // second action learns as if free while the first stays near.
    let x = DMatrix::from_fn(4, 16, |i, j| ((i * 16 + j) as f64 * 0.37).sin());
    let drift = |anchor_kl: f64, anchor_actions: Option<usize>| {
        let hyper = Hyper {
            anchor_kl,
            anchor_actions,
            ..toy_hyper()
        };
        let (start, learner) = toy_run(hyper, 3);
        let d = learner.net.actor.forward(&x) - start.net.actor.forward(&x);
        let per_action: Vec<f64> = d.row_iter().map(|r| r.norm_squared()).collect();
        per_action
    };
    let free = drift(0.0, None);
    let all = drift(50.0, None);
    let first = drift(50.0, Some(1));
    assert!(
        first[0] < 0.5 * free[0],
        "first action: {first:?} vs free {free:?}"
    );
    assert!(
        first[1] > 2.0 * all[1],
        "second action: {first:?} vs all anchored {all:?}"
    );
}

#[test]
fn a_target_kl_stops_an_updates_epochs_early() {
    // The first update's first epoch already passes a tiny target, so
    // its minibatch steps are one epoch's; without it, all ten.
    let run = |target_kl| {
        let (_, l) = toy_run(
            Hyper {
                target_kl,
                ..toy_hyper()
            },
            1,
        );
        l.adam_actor.t
    };
    let mb = toy_hyper().minibatches as u64;
    assert_eq!(run(None), 10 * mb);
    assert_eq!(run(Some(1e-12)), mb);
}

#[test]
fn training_is_a_function_of_the_seed_whatever_the_threads() {
    let hyper = toy_hyper();
    let run = |threads| {
        let mut learner = Learner::new(4, 2, hyper.clone(), 9);
        let mut envs = VecEnv::new(
            (0..hyper.envs).map(|_| PointReach::new(30)).collect(),
            threads,
        )
        .expect("threads");
        let mut state = learner.start(&mut envs).expect("start");
        let logs = learner
            .train(&mut envs, &mut state, 3, 3, |_| {})
            .expect("train");
        (
            serde_json::to_string(&learner).expect("json"),
            format!("{logs:?}"),
        )
    };
    assert_eq!(run(1), run(3));
}
