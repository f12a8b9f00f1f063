//! The learned scorer: parity with PyTorch on the pipeline's golden
//! vectors, streaming equal to batch, and load-time checks of the models.

use std::path::{Path, PathBuf};

use excaval::score::{ScoreError, Scorer};
use serde_json::Value;

fn models() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("models")
}

fn scorer() -> Scorer {
    Scorer::load(&models()).expect("the committed models load (run `make setup`)")
}

fn golden() -> Value {
    let text = std::fs::read_to_string(models().join("golden.json")).expect("golden.json");
    serde_json::from_str(&text).expect("json")
}

fn rows(v: &Value) -> Vec<Vec<f32>> {
    v.as_array().expect("rows").iter().map(flat).collect()
}

fn flat(v: &Value) -> Vec<f32> {
    match v {
        Value::Array(a) => a.iter().flat_map(flat).collect(),
        Value::Number(n) => vec![n.as_f64().expect("number") as f32],
        _ => panic!("not numeric: {v}"),
    }
}

fn assert_close(a: &[f32], b: &[f32], tol: f32, what: &str) {
    assert_eq!(a.len(), b.len(), "{what}");
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!((x - y).abs() <= tol, "{what}[{i}]: ort {x} vs PyTorch {y}");
    }
}

#[test]
fn ort_matches_pytorch_on_the_golden_vectors() {
    let s = scorer();
    let g = golden();
    // The safety model, the dynamics ensemble's first member, then each
    // further member on the same windows.
    let members = g["ensemble"].as_array().cloned().unwrap_or_default();
    assert_eq!(
        1 + members.len(),
        s.dynamic_members(),
        "golden.json's members"
    );
    let mut cases = vec![("safety".to_string(), None, g["safety"].clone(), "counts")];
    cases.push(("dynamics".into(), Some(0), g["dynamics"].clone(), "window"));
    for (k, member) in members.into_iter().enumerate() {
        let mut case = member;
        case["window"] = g["dynamics"]["window"].clone();
        cases.push((
            format!("dynamics member {}", k + 1),
            Some(k + 1),
            case,
            "window",
        ));
    }
    for (model, member, golden, input) in cases {
        let inputs = rows(&golden[input]);
        let batch = inputs.len();
        let data: Vec<f32> = inputs.concat();
        let out = match member {
            Some(k) => s.encode_dynamics(k, &data, batch),
            None => s.encode_safety(&data, batch),
        }
        .expect("runs");
        let mu: Vec<f32> = rows(&golden["mu"]).concat();
        let logvar: Vec<f32> = rows(&golden["logvar"]).concat();
        assert_close(&out[0], &mu, 1e-5, &format!("{model} mu"));
        assert_close(&out[1], &logvar, 1e-5, &format!("{model} logvar"));
        // The closed-form KL to p_E agrees with the pipeline's (float64).
        let latent = mu.len() / batch;
        for (i, kl) in golden["kl"].as_array().expect("kl").iter().enumerate() {
            let (mu, logvar) = (
                &mu[i * latent..(i + 1) * latent],
                &logvar[i * latent..(i + 1) * latent],
            );
            let ours = match member {
                Some(k) => s.kl_dynamic(k, mu, logvar).expect("a member"),
                None => s.kl_safety(mu, logvar),
            };
            let theirs = kl.as_f64().expect("kl");
            assert!(
                (ours - theirs).abs() <= 1e-6 * theirs.abs().max(1.0),
                "{model} kl {i}: {ours} vs {theirs}"
            );
        }
    }
    let z = rows(&g["decoder"]["z"]);
    let first = rows(&g["decoder"]["first"]);
    let pred = rows(&g["decoder"]["prediction"]);
    for i in 0..z.len() {
        let ours = s.predict(&z[i], &first[i]).expect("runs");
        assert_close(&ours, &pred[i], 1e-5, "decoder prediction");
    }
}

/// End to end, for ours and the paper's configuration: the metrics of a
/// test session's first points, through the Rust features (derived kinds,
/// windows, infraction counts), models and measure (prediction error or
/// KL), give the pipeline's per-point measures and display scores.
#[test]
fn the_rust_scorer_gives_the_pipelines_scores_on_its_golden_stream() {
    for folder in [models(), models().join("paper")] {
        let s = Scorer::load(&folder).expect("models load");
        let text = std::fs::read_to_string(folder.join("golden.json")).expect("golden.json");
        let g: Value = serde_json::from_str(&text).expect("json");
        let stream = &g["stream"];
        let times = stream["time"].as_array().expect("times");
        let metrics = stream["metrics"].as_object().expect("metrics");
        let samples: Vec<(f64, excaval::sim::Metrics)> = times
            .iter()
            .enumerate()
            .map(|(i, t)| {
                let mut m = excaval::sim::Metrics::default();
                for (name, values) in metrics {
                    assert!(m.set(name, values[i].as_f64().expect("value")), "{name}");
                }
                (t.as_f64().expect("time"), m)
            })
            .collect();
        let scored = s.score_session(&samples).expect("scores");
        assert_eq!(scored.points, times.len(), "{}", folder.display());
        let expected = |key: &str, i: usize| stream[key][i].as_f64().expect(key);
        for (i, step) in scored.steps.iter().enumerate() {
            let measure = step.error_dynamic.unwrap_or(step.kl_dynamic);
            let (want, got) = (expected("dynamic_measure", i), measure);
            assert!(
                (want - got).abs() <= 1e-5 * want.abs().max(1e-3),
                "{} point {i}: dynamic measure {got} vs the pipeline's {want}",
                folder.display()
            );
            let (want, got) = (expected("kl_safety", i), step.kl_safety);
            assert!(
                (want - got).abs() <= 1e-5 * want.abs().max(1.0),
                "point {i}: {got} vs {want}"
            );
            for (key, got) in [("dynamic", step.dynamic), ("safety", step.safety)] {
                let want = expected(key, i);
                assert!(
                    (want - got).abs() <= 0.05,
                    "point {i} {key}: {got} vs {want}"
                );
            }
        }
    }
}

pub(crate) fn a_session(
    style: excaval::operators::Style,
    seed: u64,
) -> Vec<(f64, excaval::sim::Metrics)> {
    sampled(
        &style.profile(),
        seed,
        excaval::operators::headless::SAMPLE_PERIOD,
    )
}

#[test]
fn streaming_and_batch_scores_agree_exactly() {
    let s = scorer();
    // A novice: long, with infractions in bursts (the aggressive operator now
    // finishes in well under a minute).
    let samples = a_session(excaval::operators::Style::Novice, 2);
    let batch = s.score_session(&samples).expect("scores");
    let mut stream = s.stream().expect("stream");
    let mut streamed = Vec::new();
    for (t, m) in &samples {
        streamed.extend(stream.push_all(*t, m).expect("scores"));
    }
    assert!(batch.points > 50, "{} points", batch.points);
    assert_eq!(streamed.len(), batch.steps.len());
    for (a, b) in streamed.iter().zip(&batch.steps) {
        assert_eq!(
            a.kl_dynamic.to_bits(),
            b.kl_dynamic.to_bits(),
            "at {}",
            a.time
        );
        assert_eq!(
            a.kl_safety.to_bits(),
            b.kl_safety.to_bits(),
            "at {}",
            a.time
        );
        assert_eq!(
            a.error_dynamic.map(f64::to_bits),
            b.error_dynamic.map(f64::to_bits),
            "at {}",
            a.time
        );
        assert_eq!(a, b);
    }
}

#[test]
fn scoring_is_deterministic_across_runs_and_loads() {
    let samples = a_session(excaval::operators::Style::Novice, 3);
    let a = scorer().score_session(&samples).expect("scores");
    let b = scorer().score_session(&samples).expect("scores");
    let c = scorer().score_session(&samples).expect("scores");
    let bits = |s: &excaval::score::SessionScore| -> Vec<u64> {
        s.steps
            .iter()
            .flat_map(|p| [p.kl_dynamic.to_bits(), p.kl_safety.to_bits()])
            .collect()
    };
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(bits(&a), bits(&c));
    assert_eq!(a, b);
}

#[test]
fn an_expert_scores_high_and_a_novice_clearly_lower() {
    let s = scorer();
    let smooth = s
        .score_session(&a_session(excaval::operators::Style::Smooth, 5))
        .expect("scores");
    let novice = s
        .score_session(&a_session(excaval::operators::Style::Novice, 5))
        .expect("scores");
    eprintln!(
        "smooth {:.1} / {:.1}, novice {:.1} / {:.1} (dynamic / safety)",
        smooth.dynamic, smooth.safety, novice.dynamic, novice.safety
    );
    // The dynamic score spreads since #14 (prediction error): the test
    // split's experts average 85.6 and the scripted smooth operator, an
    // expert by the rubric, scores in the 70s; a floor of 65 still tells it
    // from a collapsed or backwards model.
    assert!(smooth.dynamic >= 65.0, "smooth dynamic {}", smooth.dynamic);
    assert!(smooth.safety >= 80.0, "smooth safety {}", smooth.safety);
    // Clearly lower on the learned score.
    assert!(
        novice.learned < smooth.learned - 10.0,
        "novice {} vs smooth {}",
        novice.learned,
        smooth.learned
    );
    // The novice is told what to change.
    assert!(novice.steps.iter().any(|p| p
        .dynamic_advice
        .as_deref()
        .is_some_and(|a| a.contains("experts"))));
    assert!(novice.steps.iter().any(|p| p.safety_advice.is_some()));
}

/// The dial is context for the dynamics model, not advice: a session at the
/// economy setting (1,133 rpm, the real expert's) is never told to turn it,
/// however far it lies from the training experts' settings.
#[test]
fn the_advice_never_asks_to_turn_the_dial() {
    let s = scorer();
    for style in [
        excaval::operators::Style::Smooth,
        excaval::operators::Style::Novice,
    ] {
        let mut profile = style.profile();
        profile.engine_speed = 1_133.0;
        let scored = s.score_session(&sampled(&profile, 5, 1.0)).expect("scores");
        let advised: Vec<&str> = scored
            .steps
            .iter()
            .filter_map(|p| p.dynamic_advice.as_deref())
            .collect();
        assert!(
            advised.iter().all(|a| !a.contains("engine speed")),
            "{:?}",
            advised.iter().find(|a| a.contains("engine speed"))
        );
        if style == excaval::operators::Style::Novice {
            assert!(!advised.is_empty(), "the novice is still advised");
        }
    }
}

/// A copy of the models folder (its manifest and every ONNX file) to break.
pub(crate) fn copy_models() -> tempfile::TempDir {
    let dir = tempfile::tempdir().expect("tmp");
    for entry in std::fs::read_dir(models()).expect("models/") {
        let path = entry.expect("entry").path();
        let name = path
            .file_name()
            .expect("name")
            .to_string_lossy()
            .into_owned();
        if name == "manifest.json" || name.ends_with(".onnx") {
            std::fs::copy(&path, dir.path().join(&name)).expect("copy");
        }
    }
    dir
}

pub(crate) fn load_error(dir: &Path) -> String {
    match Scorer::load(dir) {
        Ok(_) => panic!("expected a load error"),
        Err(e) => e.to_string(),
    }
}

pub(crate) fn edit_manifest(dir: &Path, f: impl FnOnce(&mut Value)) {
    let p = dir.join("manifest.json");
    let mut v: Value =
        serde_json::from_str(&std::fs::read_to_string(&p).expect("read")).expect("json");
    f(&mut v);
    std::fs::write(&p, v.to_string()).expect("write");
}

#[test]
fn missing_or_mismatched_models_fail_at_load_naming_the_file() {
    // No manifest.
    let e = load_error(Path::new("/nonexistent-models"));
    assert!(e.contains("/nonexistent-models/manifest.json"), "{e}");
    // A missing model file.
    let d = copy_models();
    std::fs::remove_file(d.path().join("safety_encoder.onnx")).expect("rm");
    let e = load_error(d.path());
    assert!(
        e.contains("safety_encoder.onnx") && e.contains("no such file"),
        "{e}"
    );
    // A file that is not a model.
    let d = copy_models();
    std::fs::write(d.path().join("dynamics_encoder.onnx"), b"not a model").expect("write");
    let e = load_error(d.path());
    assert!(
        e.contains("dynamics_encoder.onnx") && e.contains("cannot load"),
        "{e}"
    );
    // The encoders swapped: names and shapes do not match.
    let d = copy_models();
    edit_manifest(d.path(), |v| {
        v["dynamics"]["encoder"] = "safety_encoder.onnx".into();
    });
    let e = load_error(d.path());
    assert!(
        e.contains("safety_encoder.onnx") && e.contains("inputs are [\"counts\"]"),
        "{e}"
    );
    // A window the model was not exported for.
    let d = copy_models();
    edit_manifest(d.path(), |v| v["window"] = 16.into());
    let e = load_error(d.path());
    let manifest: Value = serde_json::from_str(
        &std::fs::read_to_string(models().join("manifest.json")).expect("read"),
    )
    .expect("json");
    let features = manifest["dynamics"]["features"]
        .as_array()
        .map_or(0, Vec::len);
    assert!(
        e.contains("dynamics_encoder.onnx")
            && e.contains(&format!("shape [batch, 32, {features}]")),
        "{e}"
    );
    // Inconsistent manifest values.
    let too_few = format!("dynamics.min has 1 values for {features} features");
    for (edit, says) in [
        (
            Box::new(|v: &mut Value| v["dynamics"]["min"] = serde_json::json!([0.0]))
                as Box<dyn FnOnce(&mut Value)>,
            too_few.as_str(),
        ),
        (Box::new(|v: &mut Value| v["format"] = 9.into()), "format 9"),
        (
            Box::new(|v: &mut Value| v["safety"]["features"][0] = "Wind".into()),
            "\"Wind\" is not a metric",
        ),
        (
            Box::new(|v: &mut Value| v["dynamics"]["calibration"]["kl_zero"] = (-1.0).into()),
            "kl_full < kl_zero",
        ),
        (
            Box::new(|v: &mut Value| {
                v["safety"]["expert"]["cov"] = serde_json::json!([[1.0, 2.0], [2.0, 1.0]])
            }),
            "not symmetric positive definite",
        ),
        (
            Box::new(|v: &mut Value| {
                v.as_object_mut().map(|o| o.remove("window"));
            }),
            "missing field `window`",
        ),
        (
            Box::new(|v: &mut Value| {
                v["expert_rule"] =
                    serde_json::json!({"requires_completion": false, "expert_above": -25.0})
            }),
            "is not the rubric's",
        ),
        (
            // A held pace without the course's goal count to hold from.
            Box::new(|v: &mut Value| {
                v["dynamics"]["kinds"][1] = "per_minute_held".into();
                v["dynamics"]["course_goals"] = 0.0.into();
            }),
            "needs dynamics.course_goals of at least 1",
        ),
        (
            Box::new(|v: &mut Value| v["dynamics"]["pace_cap"] = (-1.0).into()),
            "dynamics.pace_cap -1 needs to be positive",
        ),
    ] {
        let d = copy_models();
        edit_manifest(d.path(), edit);
        let e = load_error(d.path());
        assert!(
            e.contains("manifest.json") && e.contains(says),
            "{says}: {e}"
        );
    }
    let _: Option<ScoreError> = None;
}

/// A session of `profile` on course `seed`, sampled every `period` s of
/// simulated time (and at its last step).
fn sampled(
    profile: &excaval::operators::SkillProfile,
    seed: u64,
    period: f64,
) -> Vec<(f64, excaval::sim::Metrics)> {
    let (_, rec) = excaval::operators::headless::run_sampled(
        excaval::SimConfig::default(),
        "sampled",
        profile,
        seed,
        seed,
        period,
    )
    .expect("runs");
    rec.samples
        .into_iter()
        .map(|s| (s.time, s.metrics))
        .collect()
}

/// Issue #14 §2: the same session recorded at 10 Hz (the live rate of
/// score frames' metrics) and at 1 Hz (Vortex's) scores within 5 points:
/// the scorer resamples both to its model rate.
#[test]
fn the_same_session_at_10_hz_and_at_1_hz_scores_within_5_points() {
    let s = scorer();
    let profile = excaval::operators::Style::Novice.profile();
    let fast = s.score_session(&sampled(&profile, 6, 0.1)).expect("scores");
    let slow = s.score_session(&sampled(&profile, 6, 1.0)).expect("scores");
    assert!(fast.points > 100, "{} points", fast.points);
    for (what, a, b) in [
        ("learned", fast.learned, slow.learned),
        ("dynamic", fast.dynamic, slow.dynamic),
        ("safety", fast.safety, slow.safety),
    ] {
        eprintln!("{what}: 10 Hz {a:.2} vs 1 Hz {b:.2}");
        assert!((a - b).abs() <= 5.0, "{what}: 10 Hz {a} vs 1 Hz {b}");
    }
}

/// Issue #14 §2: the engine-speed dial is a habit, not a skill: the same
/// driving at the economy setting and at the top one scores within 5
/// points. An operator's hands move the functions faster at a higher
/// setting (`ScriptedOperator`'s pace follows the pump's flow), so the
/// operator at 1,800 rpm is given the stroke that moves the bucket as fast
/// as at 1,133: the same path speed, only the dial (and with it the
/// engine's load) differs.
#[test]
fn the_same_driving_at_two_dial_settings_scores_within_5_points() {
    let s = scorer();
    let expert = excaval::operators::Style::Smooth.profile();
    let score = |rpm: f64| {
        let profile = excaval::operators::SkillProfile {
            engine_speed: rpm,
            speed: expert.speed * expert.engine_speed / rpm,
            ..expert.clone()
        };
        s.score_session(&sampled(&profile, 3, 1.0)).expect("scores")
    };
    let (low, top) = (score(1_133.0), score(1_800.0));
    for (what, a, b) in [
        ("learned", low.learned, top.learned),
        ("dynamic", low.dynamic, top.dynamic),
        ("safety", low.safety, top.safety),
    ] {
        eprintln!("{what}: 1,133 rpm {a:.2} vs 1,800 rpm {b:.2}");
        assert!(
            (a - b).abs() <= 5.0,
            "{what}: 1,133 rpm {a} vs 1,800 rpm {b}"
        );
    }
}
