//! The PPO loss, its gradient and three optimiser steps on one fixed case,
//! against the golden vectors in `tests/data/ppo_golden.json`. The models
//! venv's pytest (`models/pipeline/tests/test_ppo_parity.py`) checks the
//! same file against PyTorch autograd and `torch.optim.Adam`, so the two
//! tests together tie the hand-derived gradient and the optimiser to
//! PyTorch's (issue #11 §2).
//!
//! `EXCAVAL_BLESS=1 cargo test --test it ppo_parity` rewrites the file
//! from what the code computes now; without it the test fails as soon as
//! the code and the committed file disagree.

use excaval::ppo::adam::{clip_grad_norm, Adam};
use excaval::ppo::mlp::Mlp;
use excaval::ppo::policy::{ActorCritic, LossCoefs, LossParts, Minibatch};
use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{json, Value};

const GOLDEN: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/ppo_golden.json");
const REGENERATE: &str = "EXCAVAL_BLESS=1 cargo test --test it ppo_parity";

/// The real network sizes: 6 observations, 4 actions, 2 × 64 hidden.
const OBS: usize = 6;
const ACT: usize = 4;
const HIDDEN: [usize; 2] = [64, 64];
/// Samples in the minibatch.
const N: usize = 16;
/// Optimiser settings as `train.rs` (and CleanRL) use them.
const MAX_GRAD_NORM: f64 = 0.5;
const LR_ACTOR: f64 = 3e-4;
const LR_CRITIC: f64 = 1e-3;
const ADAM_EPS: f64 = 1e-5;
const STEPS: usize = 3;

const COEFS: LossCoefs = LossCoefs {
    clip: 0.2,
    clip_value: true,
    ent_coef: 0.01,
    vf_coef: 0.5,
    norm_adv: true,
};

/// `x` to a multiple of `1 / scale`: the inputs print short in the file.
fn quantise(x: f64, scale: f64) -> f64 {
    (x * scale).round() / scale
}

/// log N(a; μ, σ²) summed over the action dimensions of sample `j`.
fn log_prob(net: &ActorCritic, mean: &DMatrix<f64>, actions: &DMatrix<f64>, j: usize) -> f64 {
    (0..ACT)
        .map(|i| {
            let s = net.log_std[i].exp();
            let d = actions[(i, j)] - mean[(i, j)];
            -0.5 * d * d / (s * s) - net.log_std[i] - 0.5 * std::f64::consts::TAU.ln()
        })
        .sum()
}

/// The case: a perturbed network and a minibatch in which some ratios
/// leave the clip range and some value updates hit the value clip.
fn case() -> (ActorCritic, Minibatch) {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut net = ActorCritic::new(OBS, ACT, &HIDDEN, &mut rng);
    // Actor output gain 1 rather than 0.01, so the means are far from zero
    // and the actor's gradient is not negligible.
    if let Some(last) = net.actor.layers.last_mut() {
        last.w *= 100.0;
    }
    // Biases off zero, so every layer sees both sides of the ELU.
    for l in net.actor.layers.iter_mut().chain(&mut net.critic.layers) {
        l.b = DVector::from_fn(l.b.len(), |_, _| rng.random_range(-0.3..0.3));
    }
    net.log_std = DVector::from_vec(vec![-0.5, 0.2, 0.0, -0.3]);
    for p in net.params_mut() {
        for x in p.iter_mut() {
            *x = quantise(*x, 1e4);
        }
    }
    let obs = DMatrix::from_fn(OBS, N, |_, _| quantise(rng.random_range(-2.0..2.0), 1e3));
    let mean = net.mean_action(&obs);
    let actions = DMatrix::from_fn(ACT, N, |i, j| {
        let s = net.log_std[i].exp();
        quantise(mean[(i, j)] + s * rng.random_range(-1.5..1.5), 1e3)
    });
    // Old log-probabilities and values spread around the current ones.
    let logp = (0..N)
        .map(|j| {
            quantise(
                log_prob(&net, &mean, &actions, j) + rng.random_range(-0.6..0.6),
                1e4,
            )
        })
        .collect();
    let value = net.value(&obs);
    let mut values: Vec<f64> = value
        .iter()
        .map(|v| quantise(v + rng.random_range(-0.4..0.4), 1e4))
        .collect();
    let mut returns: Vec<f64> = value
        .iter()
        .map(|v| quantise(v + rng.random_range(-1.0..1.0), 1e4))
        .collect();
    // One value update inside the clip range where v_old + (v − v_old)
    // rounds away from v and the clipped loss comes out the larger: the
    // max then takes the clipped branch, whose clamp is not flat there, so
    // PyTorch's gradient still flows through it.
    let j = (0..N)
        .min_by(|&a, &b| value[a].abs().total_cmp(&value[b].abs()))
        .expect("samples");
    let v = value[j];
    // The target close to v on the side that makes |vc − R| > |v − R|,
    // so that the squares differ too.
    let (v_old, target) = (1..2000)
        .flat_map(|k| [k, -k])
        .map(|k| quantise(v + k as f64 * 1e-4, 1e4))
        .filter(|vo| (v - vo).abs() < COEFS.clip)
        .map(|vo| {
            let vc = vo + (v - vo);
            (vo, vc, quantise(v - 0.01 * (vc - v).signum(), 1e4))
        })
        .find(|&(_, vc, r)| vc != v && (vc - r).powi(2) > (v - r).powi(2))
        .map(|(vo, _, r)| (vo, r))
        .expect("an old value whose update rounds");
    values[j] = v_old;
    returns[j] = target;
    let adv = (0..N)
        .map(|_| quantise(rng.random_range(-2.0..2.0), 1e4))
        .collect();
    let mb = Minibatch {
        obs,
        actions,
        logp,
        adv,
        returns,
        values,
    };
    (net, mb)
}

/// A matrix as rows (`w[out][in]`, torch's `nn.Linear.weight` layout; or
/// a minibatch's samples when given its transpose).
fn rows(m: &DMatrix<f64>) -> Value {
    json!(m
        .row_iter()
        .map(|r| r.iter().copied().collect::<Vec<_>>())
        .collect::<Vec<_>>())
}

fn mlp(m: &Mlp) -> Value {
    json!(m
        .layers
        .iter()
        .map(|l| json!({ "w": rows(&l.w), "b": l.b.as_slice() }))
        .collect::<Vec<_>>())
}

/// A network (or a gradient, in the same shapes).
fn network(n: &ActorCritic) -> Value {
    json!({
        "actor": mlp(&n.actor),
        "log_std": n.log_std.as_slice(),
        "critic": mlp(&n.critic),
    })
}

fn parts(p: &LossParts) -> Value {
    json!(p)
}

/// Everything the file holds, computed now.
fn golden() -> Value {
    let (mut net, mb) = case();
    let initial = network(&net);
    let (loss, grad) = net.loss_and_grad(&mb, &COEFS);
    assert!(
        loss.clip_frac > 0.0 && loss.clip_frac < 1.0,
        "some ratios and not all should leave the clip range: {loss:?}"
    );
    // Samples whose clipped value loss is the larger (the value clip bites).
    let value = net.value(&mb.obs);
    let value_clipped = (0..N)
        .filter(|&j| {
            let d = value[j] - mb.values[j];
            if d.abs() <= COEFS.clip {
                return false;
            }
            let vc = mb.values[j] + d.clamp(-COEFS.clip, COEFS.clip);
            (vc - mb.returns[j]).powi(2) > (value[j] - mb.returns[j]).powi(2)
        })
        .count();
    assert!(
        value_clipped > 0 && value_clipped < N,
        "some value updates and not all should hit the value clip: {value_clipped} of {N}"
    );
    // The optimisers exactly as train.rs builds and steps them.
    let sizes = |p: &[&[f64]]| p.iter().map(|t| t.len()).collect::<Vec<_>>();
    let split = net.actor_tensors();
    let params = net.params();
    let (actor, critic) = params.split_at(split);
    let mut adam_actor = Adam::new(LR_ACTOR, ADAM_EPS, &sizes(actor));
    let mut adam_critic = Adam::new(LR_CRITIC, ADAM_EPS, &sizes(critic));
    let mut steps = Vec::new();
    for step in 0..STEPS {
        let (p, mut g) = net.loss_and_grad(&mb, &COEFS);
        let norm = clip_grad_norm(&mut g.params_mut(), MAX_GRAD_NORM);
        if step == 0 {
            assert!(
                norm > MAX_GRAD_NORM,
                "the gradient should be clipped: {norm}"
            );
        }
        let grads = g.params();
        let (g_actor, g_critic) = grads.split_at(split);
        let mut params = net.params_mut();
        let (p_actor, p_critic) = params.split_at_mut(split);
        adam_actor.step(p_actor, g_actor);
        adam_critic.step(p_critic, g_critic);
        steps.push(json!({ "loss": parts(&p), "grad_norm": norm, "net": network(&net) }));
    }
    json!({
        "about": format!(
            "Written by tests/it/ppo_parity.rs ({REGENERATE}); checked against PyTorch by \
             models/pipeline/tests/test_ppo_parity.py. Matrices are w[out][in] as torch's \
             nn.Linear, minibatch rows are samples; grad is the loss's gradient at net; each step \
             recomputes loss and grad, clips the joint norm (grad_norm is before clipping) and \
             steps one Adam over the actor and log_std and one over the critic. Computed \
             numbers are rounded to 1e-13."
        ),
        "coefs": {
            "clip": COEFS.clip,
            "clip_value": COEFS.clip_value,
            "ent_coef": COEFS.ent_coef,
            "vf_coef": COEFS.vf_coef,
            "norm_adv": COEFS.norm_adv,
        },
        "optimiser": {
            "max_grad_norm": MAX_GRAD_NORM,
            "lr_actor": LR_ACTOR,
            "lr_critic": LR_CRITIC,
            "eps": ADAM_EPS,
            "betas": [adam_actor.beta1, adam_actor.beta2],
        },
        "net": initial,
        "minibatch": {
            "obs": rows(&mb.obs.transpose()),
            "actions": rows(&mb.actions.transpose()),
            "logp": mb.logp,
            "adv": mb.adv,
            "returns": mb.returns,
            "values": mb.values,
        },
        "loss": parts(&loss),
        "grad": network(&grad),
        "steps": steps,
    })
}

/// JSON with every container of scalars on one line (a tensor row, a
/// bias, the coefficients) and the rest indented: compact, and a diff of
/// the file still shows where it changed.
fn write(v: &Value, indent: usize, out: &mut String) {
    let scalar = |x: &Value| !x.is_array() && !x.is_object();
    let pad = "  ".repeat(indent + 1);
    match v {
        Value::Array(items) if !items.iter().all(scalar) => {
            out.push_str("[\n");
            for (k, x) in items.iter().enumerate() {
                out.push_str(&pad);
                write(x, indent + 1, out);
                out.push_str(if k + 1 < items.len() { ",\n" } else { "\n" });
            }
            out.push_str(&"  ".repeat(indent));
            out.push(']');
        }
        Value::Object(map) if !map.values().all(scalar) => {
            out.push_str("{\n");
            for (k, (key, x)) in map.iter().enumerate() {
                out.push_str(&pad);
                out.push_str(&Value::String(key.clone()).to_string());
                out.push_str(": ");
                write(x, indent + 1, out);
                out.push_str(if k + 1 < map.len() { ",\n" } else { "\n" });
            }
            out.push_str(&"  ".repeat(indent));
            out.push('}');
        }
        _ => out.push_str(&v.to_string()),
    }
}

/// Every number to 1e-13, a tenth of the check's tolerance: a fifth
/// shorter than all the digits. The inputs are multiples of 1e-3 or 1e-4
/// and stay exact.
fn rounded(v: &Value) -> Value {
    match v {
        Value::Number(n) if n.is_f64() => {
            Value::from(quantise(n.as_f64().unwrap_or(f64::NAN), 1e13))
        }
        Value::Array(items) => Value::Array(items.iter().map(rounded).collect()),
        Value::Object(map) => {
            Value::Object(map.iter().map(|(k, x)| (k.clone(), rounded(x))).collect())
        }
        other => other.clone(),
    }
}

/// Every difference between the file's value and the computed one: a
/// number off by more than `tol`, or a different shape.
fn diff(path: &str, file: &Value, now: &Value, tol: f64, out: &mut Vec<String>) {
    match (file, now) {
        (Value::Number(a), Value::Number(b)) => {
            let (a, b) = (
                a.as_f64().unwrap_or(f64::NAN),
                b.as_f64().unwrap_or(f64::NAN),
            );
            // NaN on either side counts as a difference.
            if (a - b).abs() > tol || a.is_nan() || b.is_nan() {
                out.push(format!("{path}: file {a:e}, now {b:e}"));
            }
        }
        (Value::Array(a), Value::Array(b)) if a.len() == b.len() => {
            for (k, (x, y)) in a.iter().zip(b).enumerate() {
                diff(&format!("{path}[{k}]"), x, y, tol, out);
            }
        }
        (Value::Object(a), Value::Object(b))
            if a.len() == b.len() && a.keys().all(|k| b.contains_key(k)) =>
        {
            for (k, x) in a {
                diff(&format!("{path}.{k}"), x, &b[k], tol, out);
            }
        }
        (a, b) if a == b => {}
        (a, b) => out.push(format!(
            "{path}: the file has {}, the code now {}",
            shape(a),
            shape(b)
        )),
    }
}

/// A value's kind and size, for a shape mismatch.
fn shape(v: &Value) -> String {
    match v {
        Value::Array(a) => format!("an array of {}", a.len()),
        Value::Object(m) => format!("an object with {:?}", m.keys().collect::<Vec<_>>()),
        other => other.to_string(),
    }
}

#[test]
fn the_committed_ppo_golden_vectors_are_what_the_rust_ppo_computes() {
    let now = golden();
    if std::env::var("EXCAVAL_BLESS").as_deref() == Ok("1") {
        let mut text = String::new();
        write(&rounded(&now), 0, &mut text);
        text.push('\n');
        std::fs::write(GOLDEN, text).expect("write tests/data/ppo_golden.json");
        return;
    }
    let text = std::fs::read_to_string(GOLDEN)
        .unwrap_or_else(|e| panic!("read {GOLDEN}: {e}; write it with `{REGENERATE}`"));
    let file: Value = serde_json::from_str(&text).expect("tests/data/ppo_golden.json is JSON");
    let mut errors = Vec::new();
    diff("", &file, &now, 1e-12, &mut errors);
    assert!(
        errors.is_empty(),
        "tests/data/ppo_golden.json is not what src/ppo computes now ({} mismatches, first: \
         {:?}). If the change is intended, regenerate it with `{REGENERATE}`, rerun \
         `python -m pytest tests/test_ppo_parity.py` in models/pipeline (PyTorch must still \
         agree) and commit the file.",
        errors.len(),
        &errors[..errors.len().min(5)]
    );
}
