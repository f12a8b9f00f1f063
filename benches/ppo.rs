//! PPO's costs, side by side with PyTorch eager doing the same work.
//!
//! - act: the actor-critic's forward pass for 8 environments' observations
//!   (what every rollout step runs);
//! - update: one minibatch of 64 — loss and gradient, gradient-norm clip,
//!   two Adam steps — on the 19 → 64 → 64 networks (what every update runs
//!   32 × 10 times), on one thread (as PyTorch's side) and on two (the
//!   actor's and the critic's halves side by side, as training runs it);
//! - environment: excavator steps per second, task reward without the
//!   scorer and with the learned rewards (one thread);
//! - the whole loop (#11 §5): PPO training — rollouts of 8 environments on
//!   both cores and the updates (10 epochs of 32 minibatches) — in
//!   environment steps per second, and beside it, in the same round, the
//!   same 8 environments stepped bare on both cores with random actions:
//!   the ratio is what PPO's own work costs the environment's rate;
//! - PyTorch eager (`models/pipeline/excaval_pipeline/bench_ppo.py`, one
//!   thread, float64, the same shapes): act and update, run between our
//!   rounds.
//!
//! Prints each round and the medians; the ratios are the figures to quote.
//! Run: `make bench-ppo`.

mod common;

use std::path::Path;
use std::time::Instant;

use common::median;

use excaval::ppo::adam::Adam;
use excaval::ppo::env::Env;
use excaval::ppo::excavator::{ExcavatorConfig, ExcavatorEnv, RewardMode};
use excaval::ppo::policy::{ActorCritic, LossCoefs, Minibatch};
use excaval::ppo::run::environments;
use excaval::ppo::train::{minibatch_step, Hyper, Learner, Moving};
use nalgebra::DMatrix;
use rand::SeedableRng;

const ROUNDS: usize = 5;

/// Seconds per call of `f`, over `n` calls.
fn time(n: usize, mut f: impl FnMut()) -> f64 {
    let t0 = Instant::now();
    for _ in 0..n {
        f();
    }
    t0.elapsed().as_secs_f64() / n as f64
}

/// Environment steps per second, random actions, `steps` steps.
fn env_rate(reward: RewardMode, scorer: Option<excaval::score::Scorer>, steps: usize) -> f64 {
    let mut env = ExcavatorEnv::new(loop_config(reward), scorer).unwrap_or_else(|e| panic!("{e}"));
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    env.reset(0).unwrap_or_else(|e| panic!("{e}"));
    let t0 = Instant::now();
    for _ in 0..steps {
        use rand::Rng;
        let a: Vec<f64> = (0..4).map(|_| rng.random_range(-1.0..1.0)).collect();
        let t = env.step(&a).unwrap_or_else(|e| panic!("{e}"));
        if t.terminated || t.truncated {
            env.reset(0).unwrap_or_else(|e| panic!("{e}"));
        }
    }
    steps as f64 / t0.elapsed().as_secs_f64()
}

/// The environment's settings: Table 5's (280-step episodes).
fn loop_config(reward: RewardMode) -> ExcavatorConfig {
    ExcavatorConfig {
        reward,
        max_steps: 280,
        ..Default::default()
    }
}

/// Environment steps per second of PPO training (`updates` updates of the
/// default hyperparameters: 8 × 256 steps each), and of the same 8
/// environments stepped bare for as many steps, random actions, both on
/// `threads` threads. The environments are built and reset before either
/// clock starts.
fn loop_rates(
    reward: RewardMode,
    scorer: Option<&excaval::score::Scorer>,
    updates: usize,
    threads: usize,
) -> (f64, f64) {
    let hyper = Hyper::default();
    let config = loop_config(reward);
    let fail = |e: excaval::ppo::PpoError| -> ! { panic!("{e}") };
    let mut envs = environments(&config, hyper.envs, threads, scorer).unwrap_or_else(|e| fail(e));
    let (obs, act) = envs
        .first()
        .map(|e| (e.obs_dim(), e.act_dim()))
        .unwrap_or_else(|| panic!("no environments"));
    let mut learner = Learner::new(obs, act, hyper.clone(), 1);
    let mut state = learner.start(&mut envs).unwrap_or_else(|e| fail(e));
    let t0 = Instant::now();
    learner
        .train(&mut envs, &mut state, updates, updates, |_| {})
        .unwrap_or_else(|e| fail(e));
    let steps = (updates * hyper.envs * hyper.rollout) as f64;
    let trained = steps / t0.elapsed().as_secs_f64();

    let mut bare = environments(&config, hyper.envs, threads, scorer).unwrap_or_else(|e| fail(e));
    let seeds: Vec<u64> = (0..hyper.envs as u64).collect();
    bare.reset(&seeds).unwrap_or_else(|e| fail(e));
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let t0 = Instant::now();
    // Stepped from one of the workers, as training's rollouts are.
    bare.on_workers(|bare| {
        for _ in 0..updates * hyper.rollout {
            use rand::Rng;
            let actions: Vec<Vec<f64>> = (0..hyper.envs)
                .map(|_| (0..act).map(|_| rng.random_range(-1.0..1.0)).collect())
                .collect();
            let out = bare.step(&actions).unwrap_or_else(|e| fail(e));
            for (i, t) in out.iter().enumerate() {
                if t.terminated || t.truncated {
                    bare.reset_one(i, i as u64).unwrap_or_else(|e| fail(e));
                }
            }
        }
    });
    (trained, steps / t0.elapsed().as_secs_f64())
}

fn main() {
    // `cargo test --all-targets` runs this binary too, without `--bench`:
    // then one quick round checks it works, and times nothing.
    let benching = std::env::args().any(|a| a == "--bench");
    let (rounds, calls, env_steps, loop_updates) = if benching {
        (ROUNDS, 2_000, 3_000, 3)
    } else {
        (1, 5, 20, 0)
    };
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let models = root.join("models");
    let python = common::venv_python(&models);
    let scorer = excaval::score::Scorer::load(&models).ok();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let mut net = ActorCritic::new(19, 4, &[64, 64], &mut rng);
    let obs8 = DMatrix::from_fn(19, 8, |i, j| ((i * 7 + j * 3) % 11) as f64 / 5.0 - 1.0);
    let n = 64;
    let obs = DMatrix::from_fn(19, n, |i, j| ((i * 5 + j * 7) % 13) as f64 / 6.0 - 1.0);
    let (actions, logp, values) = net.act(&obs, &mut rng);
    let mb = Minibatch {
        obs,
        actions,
        logp: logp.iter().map(|l| l - 0.05).collect(),
        adv: (0..n).map(|j| ((j * 7) % 5) as f64 - 2.0).collect(),
        returns: values.iter().map(|v| v + 0.5).collect(),
        values,
    };
    let coefs = LossCoefs {
        clip: 0.2,
        clip_value: true,
        ent_coef: 0.0,
        vf_coef: 0.5,
        norm_adv: true,
    };
    let split = net.actor_tensors();
    let sizes: Vec<usize> = net.params().iter().map(|p| p.len()).collect();
    let mut adam_a = Adam::new(3e-4, 1e-5, &sizes[..split]);
    let mut adam_c = Adam::new(1e-3, 1e-5, &sizes[split..]);
    let pool = |n| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap_or_else(|e| panic!("{e}"))
    };
    let (one_thread, two_threads) = (pool(1), pool(2));
    println!("19 → 64 → 64 actor and critic; act on 8 observations, update on a minibatch of {n}; {rounds} rounds");
    let (mut acts, mut updates, mut t_acts, mut t_updates, mut plain, mut scored) =
        (vec![], vec![], vec![], vec![], vec![], vec![]);
    let mut updates_two = vec![];
    let mut loops: std::collections::BTreeMap<&str, Vec<(f64, f64)>> = Default::default();
    for round in 0..rounds {
        let act = time(calls, || {
            std::hint::black_box(net.act(&obs8, &mut rng));
        });
        let mut update_on = |pool: &rayon::ThreadPool| {
            pool.install(|| {
                time(calls, || {
                    minibatch_step(
                        &mut net,
                        [&mut adam_a, &mut adam_c],
                        &mb,
                        &coefs,
                        0.5,
                        Moving::ALL,
                        None,
                    );
                })
            })
        };
        // One thread, as PyTorch's side; and on two (the actor and critic
        // halves side by side, as training runs it).
        let update = update_on(&one_thread);
        let update_two = update_on(&two_threads);
        let rate = env_rate(RewardMode::Task, None, env_steps);
        let rate_scored = scorer
            .clone()
            .map(|s| env_rate(RewardMode::DynamicSafety, Some(s), env_steps));
        print!(
            "round {round}: act {:.1} µs, update {:.1} µs (two threads {:.1} µs); environment {:.0} steps/s (task), {} (learned rewards)",
            act * 1e6,
            update * 1e6,
            update_two * 1e6,
            rate,
            rate_scored.map_or("—".into(), |r| format!("{r:.0} steps/s"))
        );
        if loop_updates > 0 {
            for (name, reward, s) in [
                ("task", RewardMode::Task, None),
                ("learned", RewardMode::DynamicSafety, scorer.as_ref()),
            ] {
                if reward != RewardMode::Task && s.is_none() {
                    continue;
                }
                let (trained, bare) = loop_rates(reward, s, loop_updates, 2);
                print!(
                    "; loop ({name}) {trained:.0} steps/s vs bare {bare:.0} ({:.2})",
                    trained / bare
                );
                loops.entry(name).or_default().push((trained, bare));
            }
        }
        acts.push(act);
        updates.push(update);
        updates_two.push(update_two);
        plain.push(rate);
        if let Some(r) = rate_scored {
            scored.push(r);
        }
        if benching && python.is_file() {
            match common::run_pytorch(
                &python,
                &models,
                "excaval_pipeline.bench_ppo",
                [calls.to_string()],
            ) {
                Some(v) => {
                    let a = v["act"].as_f64().unwrap_or(f64::NAN);
                    let u = v["update"].as_f64().unwrap_or(f64::NAN);
                    println!(
                        "; PyTorch eager act {:.1} µs, update {:.1} µs",
                        a * 1e6,
                        u * 1e6
                    );
                    t_acts.push(a);
                    t_updates.push(u);
                }
                None => println!("; PyTorch run failed"),
            }
        } else {
            println!("{}", common::PYTORCH_SKIPPED);
        }
    }
    let (a, u, u2) = (median(acts), median(updates), median(updates_two));
    println!(
        "median: act {:.1} µs, update {:.1} µs (two threads {:.1} µs); environment {:.0} steps/s (task){}",
        a * 1e6,
        u * 1e6,
        u2 * 1e6,
        median(plain),
        if scored.is_empty() {
            String::new()
        } else {
            format!(", {:.0} steps/s (learned rewards)", median(scored))
        }
    );
    // What one update costs of the loop: its minibatches at the two-thread
    // time measured above, against an update's whole time at the loop's
    // rate (the rest is the rollout).
    let hyper = Hyper::default();
    let minibatches = (hyper.epochs * hyper.minibatches) as f64;
    let steps_per_update = (hyper.envs * hyper.rollout) as f64;
    let update_s = minibatches * u2;
    for (name, rates) in &loops {
        let ratios: Vec<f64> = rates.iter().map(|(t, b)| t / b).collect();
        let trained = median(rates.iter().map(|r| r.0).collect());
        println!(
            "whole loop ({name}, 8 environments on 2 threads): {trained:.0} env steps/s training, {:.0} bare; ratio {:.2} (median of the rounds' side-by-side ratios); the update's {minibatches} minibatches ≈ {:.0} % of the loop's time",
            median(rates.iter().map(|r| r.1).collect()),
            median(ratios),
            100.0 * update_s * trained / steps_per_update
        );
    }
    if !t_acts.is_empty() {
        let (ta, tu) = (median(t_acts), median(t_updates));
        println!(
            "PyTorch eager: act {:.1} µs, update {:.1} µs; ratios: act {:.1}× faster, update {:.1}× faster",
            ta * 1e6,
            tu * 1e6,
            ta / a,
            tu / u
        );
    }
}
