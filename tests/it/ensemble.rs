//! The dynamics ensemble: its scores are its members', and its manifest
//! and member files are checked at load. Built from the committed files
//! alone (a second member of the same encoder with another p_E and
//! calibration), so it runs whatever the committed models are.

use excaval::score::Scorer;
use serde_json::Value;

use crate::scorer::{a_session, copy_models, edit_manifest, load_error};

/// The committed models as a single model: the dynamics ensemble's first
/// member alone (the committed models themselves when they are one).
fn single_model() -> tempfile::TempDir {
    let d = copy_models();
    edit_manifest(d.path(), |v| {
        v["format"] = 1.into();
        if let Some(d) = v["dynamics"].as_object_mut() {
            d.remove("ensemble");
        }
    });
    d
}

/// The first member and a second of the same encoder with another p_E (its
/// mean moved by 0.5 a dimension) and a calibration twice as wide: an
/// ensemble whose members' scores differ, from the committed files alone.
fn two_members() -> (tempfile::TempDir, excaval::score::manifest::Calibration) {
    let d = single_model();
    let mut calibration = None;
    edit_manifest(d.path(), |v| {
        let dynamics = &v["dynamics"];
        let mut expert = dynamics["expert"].clone();
        for m in expert["mean"].as_array_mut().expect("mean") {
            *m = (m.as_f64().expect("mean") + 0.5).into();
        }
        let c = excaval::score::manifest::Calibration {
            kl_full: 2.0
                * dynamics["calibration"]["kl_full"]
                    .as_f64()
                    .expect("kl_full"),
            kl_zero: 2.0
                * dynamics["calibration"]["kl_zero"]
                    .as_f64()
                    .expect("kl_zero"),
        };
        calibration = Some(c);
        let member = serde_json::json!({
            "seed": 107,
            "encoder": dynamics["encoder"].clone(),
            "expert": expert,
            "calibration": {"kl_full": c.kl_full, "kl_zero": c.kl_zero},
        });
        v["format"] = 2.into();
        v["dynamics"]["ensemble"] = Value::Array(vec![member]);
    });
    (d, calibration.expect("edited"))
}

/// The dynamics ensemble's scores are its members': the KL their mean,
/// the display score the mean of each member's display of its own KL, the
/// first member's KL the single model's bit for bit, the safety score
/// untouched; streaming agrees with batch.
#[test]
fn an_ensembles_dynamic_score_is_the_mean_of_its_members_display_scores() {
    let single_dir = single_model();
    let (ensemble_dir, second) = two_members();
    let single = Scorer::load(single_dir.path()).expect("single model loads");
    let ensemble = Scorer::load(ensemble_dir.path()).expect("ensemble loads");
    assert_eq!(
        (single.dynamic_members(), ensemble.dynamic_members()),
        (1, 2)
    );
    assert!(
        ensemble.config().line().contains("mean of 2 models"),
        "{}",
        ensemble.config().line()
    );
    let first = single
        .dynamic_calibrations()
        .next()
        .expect("a first member");
    let samples = a_session(excaval::operators::Style::Novice, 2);
    let a = single.score_session(&samples).expect("scores");
    let b = ensemble.score_session(&samples).expect("scores");
    assert_eq!(a.steps.len(), b.steps.len());
    let mut differ = 0;
    for (x, y) in a.steps.iter().zip(&b.steps) {
        assert_eq!(x.kl_dynamic_members, vec![x.kl_dynamic]);
        assert_eq!(y.kl_dynamic_members.len(), 2);
        assert_eq!(y.kl_dynamic_members[0].to_bits(), x.kl_dynamic.to_bits());
        let mean_kl = (y.kl_dynamic_members[0] + y.kl_dynamic_members[1]) / 2.0;
        assert_eq!(y.kl_dynamic.to_bits(), mean_kl.to_bits());
        let display = (first.display(y.kl_dynamic_members[0])
            + second.display(y.kl_dynamic_members[1]))
            / 2.0;
        assert_eq!(y.dynamic.to_bits(), display.to_bits(), "at {}", y.time);
        assert_eq!(x.dynamic.to_bits(), first.display(x.kl_dynamic).to_bits());
        assert_eq!(
            (x.safety.to_bits(), x.kl_safety.to_bits()),
            (y.safety.to_bits(), y.kl_safety.to_bits())
        );
        differ += usize::from(x.dynamic != y.dynamic);
    }
    assert!(
        differ > a.steps.len() / 2,
        "the second member moves the score: {differ} of {}",
        a.steps.len()
    );
    let mut stream = ensemble.stream().expect("stream");
    let mut streamed = Vec::new();
    for (t, m) in &samples {
        streamed.extend(stream.push_all(*t, m).expect("scores"));
    }
    assert_eq!(streamed, b.steps);
}

#[test]
fn an_ensembles_manifest_and_members_are_checked_at_load() {
    type Edit = fn(&mut Value);
    let cases: [(&str, Edit); 5] = [
        ("format 1 has no dynamics.ensemble", |v| {
            v["format"] = 1.into()
        }),
        ("needs a dynamics.ensemble", |v| {
            v["dynamics"]["ensemble"] = Value::Array(vec![]);
        }),
        ("this build reads 1 and 2", |v| v["format"] = 3.into()),
        ("scores by KL", |v| {
            v["dynamics"]["score"] = "prediction_error".into()
        }),
        ("dynamics.ensemble[0].expert.mean has 1 values", |v| {
            v["dynamics"]["ensemble"][0]["expert"] =
                serde_json::json!({"mean": [0.0], "cov": [[1.0]]});
        }),
    ];
    for (want, edit) in cases {
        let (d, _) = two_members();
        edit_manifest(d.path(), edit);
        let e = load_error(d.path());
        assert!(e.contains(want), "{want}: {e}");
    }
    // A member's encoder missing, or not a dynamics encoder: named.
    for (file, says) in [
        ("dynamics_encoder_9.onnx", "no such file"),
        ("safety_encoder.onnx", "inputs are [\"counts\"]"),
    ] {
        let (d, _) = two_members();
        edit_manifest(d.path(), |v| {
            v["dynamics"]["ensemble"][0]["encoder"] = file.into();
        });
        let e = load_error(d.path());
        assert!(e.contains(file) && e.contains(says), "{e}");
    }
    // Asking for a member the scorer does not have is an error, not a panic.
    let s = Scorer::load(two_members().0.path()).expect("loads");
    assert!(s.kl_dynamic(2, &[0.0; 8], &[0.0; 8]).is_err());
}
