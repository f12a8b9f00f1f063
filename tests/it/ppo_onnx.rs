//! The policy exported as ONNX runs in ONNX Runtime as the Rust forward
//! pass does (issue #11 §3): same actions within 1e-5, normalisation and
//! both clips inside the graph.

use excaval::ppo::mlp::{Dense, Mlp};
use excaval::ppo::normalize::ObsNorm;
use excaval::ppo::onnx::{policy_onnx, save_policy_onnx};
use excaval::ppo::train::mix;
use excaval::ppo::{Hyper, Learner, PolicyFile};
use nalgebra::{DMatrix, DVector};
use ort::session::Session;
use ort::value::Tensor;

const OBS: usize = 19;
const ACT: usize = 4;
const BATCH: usize = 64;

/// A deterministic number in [−1, 1) from a seed and two indices.
fn unit(a: u64, b: u64) -> f64 {
    (mix(7, a, b) >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}

/// A fresh learner's policy made non-trivial: observation statistics far
/// from (0, 1), some variances tiny so that normalised inputs reach the
/// ±10 clip, nonzero biases, and an actor output layer scaled up from
/// CleanRL's 0.01 gain so that some actions reach the ±1 clip.
fn policy_file() -> PolicyFile {
    let learner = Learner::new(OBS, ACT, Hyper::default(), 7);
    let mut f = PolicyFile::from_learner(&learner, serde_json::json!({}));
    for k in 0..OBS {
        f.obs_mean[k] = 3.0 * unit(1, k as u64);
        f.obs_var[k] = if k % 4 == 0 {
            1e-3
        } else {
            0.05 + 4.0 * unit(2, k as u64).abs()
        };
    }
    let last = f.actor.len() - 1;
    for (i, l) in f.actor.iter_mut().chain(f.critic.iter_mut()).enumerate() {
        for (j, b) in l.b.iter_mut().enumerate() {
            *b = 0.1 * unit(3 + i as u64, j as u64);
        }
    }
    for row in &mut f.actor[last].w {
        for w in row {
            *w *= 40.0;
        }
    }
    f
}

/// Raw observations around the means, wide enough to leave the clip.
fn observations(f: &PolicyFile) -> Vec<Vec<f64>> {
    (0..BATCH)
        .map(|i| {
            (0..OBS)
                .map(|k| f.obs_mean[k] + 2.5 * unit(100 + i as u64, k as u64))
                .collect()
        })
        .collect()
}

/// The critic of the file in f64, as the trainer computes it.
fn rust_value(f: &PolicyFile, raw: &[f64]) -> f64 {
    let critic = Mlp {
        layers: f
            .critic
            .iter()
            .map(|l| Dense {
                w: DMatrix::from_fn(l.w.len(), l.w[0].len(), |r, c| l.w[r][c]),
                b: DVector::from_vec(l.b.clone()),
            })
            .collect(),
    };
    let mut x = raw.to_vec();
    normaliser(f).apply(&mut x);
    critic.forward(&DMatrix::from_column_slice(OBS, 1, &x))[0]
}

fn normaliser(f: &PolicyFile) -> ObsNorm {
    let mut n = ObsNorm::new(OBS);
    n.rms.mean = f.obs_mean.clone();
    n.rms.var = f.obs_var.clone();
    n
}

#[test]
fn an_exported_policy_runs_in_ort_as_the_rust_forward_pass() {
    let f = policy_file();
    let policy = f.policy().expect("valid policy");
    let obs = observations(&f);

    // The test means something only if both clips are reached and not
    // everything is saturated.
    let norm = normaliser(&f);
    let clipped_inputs = obs
        .iter()
        .flat_map(|o| {
            let mut x = o.clone();
            norm.apply(&mut x);
            x
        })
        .filter(|v| v.abs() == 10.0)
        .count();
    let want: Vec<Vec<f64>> = obs.iter().map(|o| policy.act(o)).collect();
    let flat_want: Vec<f64> = want.iter().flatten().copied().collect();
    let at = |v: f64| flat_want.iter().filter(|a| **a == v).count();
    let inside = flat_want.iter().filter(|a| a.abs() < 0.9).count();
    assert!(clipped_inputs > 0, "no normalised input reaches ±10");
    assert!(at(1.0) > 0 && at(-1.0) > 0, "no action reaches ±1");
    assert!(inside > BATCH, "actions are nearly all saturated");

    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("policy.onnx");
    save_policy_onnx(&f, &path).expect("exported");
    let env =
        excaval::score::runtime::environment().expect("ONNX Runtime loads (run `make setup`)");
    let mut session = Session::builder(env)
        .and_then(|mut b| b.commit_from_file(&path))
        .expect("model loads");
    let names: Vec<&str> = session.outputs().iter().map(|o| o.name()).collect();
    assert_eq!(names, ["action", "value"]);
    assert_eq!(session.inputs()[0].name(), "obs");

    let input: Vec<f32> = obs.iter().flatten().map(|&v| v as f32).collect();
    let x = Tensor::from_array(([BATCH, OBS], input.into_boxed_slice())).expect("tensor");
    let out = session.run(ort::inputs!["obs" => x]).expect("runs");
    let (shape, got) = out["action"]
        .try_extract_tensor::<f32>()
        .expect("f32 action");
    assert_eq!(shape.to_vec(), vec![BATCH as i64, ACT as i64]);
    let worst = got
        .iter()
        .zip(&flat_want)
        .map(|(g, w)| (f64::from(*g) - w).abs())
        .fold(0.0, f64::max);
    eprintln!("largest |ort − Rust| action difference: {worst:e}");
    assert!(worst <= 1e-5, "actions differ by up to {worst}");

    let (shape, values) = out["value"].try_extract_tensor::<f32>().expect("f32 value");
    assert_eq!(shape.to_vec(), vec![BATCH as i64, 1]);
    let worst_value = values
        .iter()
        .zip(&obs)
        .map(|(g, o)| (f64::from(*g) - rust_value(&f, o)).abs())
        .fold(0.0, f64::max);
    eprintln!("largest |ort − Rust| value difference: {worst_value:e}");
    assert!(worst_value <= 1e-5, "values differ by up to {worst_value}");
}

#[test]
fn a_policy_file_with_mismatched_shapes_is_not_exported() {
    let mut f = policy_file();
    f.obs_mean.pop();
    let err = policy_onnx(&f).expect_err("refused").to_string();
    assert!(err.contains("shapes disagree"), "{err}");

    let mut f = policy_file();
    f.actor[1].w[3].push(0.0);
    let err = policy_onnx(&f).expect_err("refused").to_string();
    assert!(err.contains("actor layer 1: ragged"), "{err}");
}
