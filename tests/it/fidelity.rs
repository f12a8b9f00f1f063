//! The fidelity report (issue #13 §4): the feature function on a fixture
//! whose features are known by hand (tests/data/vortex/README.md), the
//! command's JSON and report, and its errors on bad input.

use excaval::fidelity::{self, features::index, FidelityError};

use crate::common::excaval;

const FIXTURE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/tests/data/vortex/fidelity.csv"
);
/// A wide fixture with every column the reader requires but no engine
/// columns.
const NO_ENGINE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/vortex/wide.csv");

fn read(path: &str) -> excaval::vortex::ReadFile {
    let text = std::fs::read_to_string(path).expect("fixture");
    excaval::vortex::read(&text, path, None).expect("a valid Vortex file")
}

fn feature(f: &[Option<f64>], name: &str) -> f64 {
    let k = index(name).unwrap_or_else(|| panic!("no feature {name}"));
    f[k].unwrap_or_else(|| panic!("{name} undefined"))
}

#[test]
fn features_of_the_fixture_are_the_ones_computed_by_hand() {
    let measured = fidelity::real_sessions(&read(FIXTURE).sessions, FIXTURE).expect("measured");
    assert_eq!(measured.len(), 2);
    let a = &measured[0].features;
    let expect = [
        ("duration", 12.0),
        ("goals", 3.0),
        ("goals_per_min", 15.0),
        ("poles_touched", 1.0),
        ("poles_fell", 1.0),
        ("balls_knocked", 1.0),
        ("equipment_collisions", 0.0),
        ("arc_restarts", 0.0),
        ("burstiness", 2.0 / 3.0),
        ("idle_time", 0.0),
        ("engine_speed", 1200.0),
        ("power_avg_final", 20.0),
        ("torque_avg_final", 30.0),
        ("fuel_avg_final", 4.5),
        // Shorter than 60 s: the 60-s values are the final ones.
        ("power_avg_60s", 20.0),
        ("fuel_avg_60s", 4.5),
        ("no_load_torque", 180.0),
        // Running torques 180 … 500: the 90th percentile's rank is 8 of 0–9.
        ("working_torque", 400.0),
        ("power_ratio", 1.0),
        ("engine_off_start", 3.0),
    ];
    for (name, want) in expect {
        let got = feature(a, name);
        assert!((got - want).abs() < 1e-9, "fid-a {name}: {got} ≠ {want}");
    }
    let b = &measured[1].features;
    for (name, want) in [
        ("goals_per_min", 12.0),
        ("burstiness", 0.0),
        ("idle_time", 2.0),
        ("engine_speed", 1800.0),
        ("no_load_torque", 190.0),
        ("working_torque", 450.0),
        ("engine_off_start", 1.0),
    ] {
        let got = feature(b, name);
        assert!((got - want).abs() < 1e-9, "fid-b {name}: {got} ≠ {want}");
    }
}

#[test]
fn features_do_not_depend_on_the_sample_rate() {
    // The same session at 10 Hz (each 1 Hz row held for ten samples) has
    // the same features: the function resamples to 1 Hz first.
    let file = read(FIXTURE);
    let s = &file.sessions[0];
    let slow = s.samples();
    let fast: Vec<(f64, excaval::sim::Metrics)> = slow
        .iter()
        .flat_map(|(t, m)| (0..10).map(move |k| (t + 0.1 * f64::from(k), m.clone())))
        .collect();
    let (a, b) = (
        fidelity::features(&slow).expect("1 Hz"),
        fidelity::features(&fast).expect("10 Hz"),
    );
    for (k, f) in fidelity::FEATURES.iter().enumerate() {
        let (x, y) = (a[k].unwrap_or(f64::NAN), b[k].unwrap_or(f64::NAN));
        // Only the held tail (0.9 s past the last 1 Hz row) differs, and
        // no feature reads it but the grid's end: a 1 Hz grid from 0 to
        // 12.9 s has the same points.
        assert!((x - y).abs() < 1e-9, "{}: {x} vs {y}", f.name);
    }
}

#[test]
fn a_file_without_engine_columns_is_refused_with_the_column_named() {
    let e = fidelity::real_sessions(&read(NO_ENGINE).sessions, NO_ENGINE)
        .expect_err("no engine columns");
    assert!(matches!(e, FidelityError::MissingColumn { .. }), "{e}");
    assert!(e.to_string().contains("Engine RPM (%)"), "{e}");
}

#[test]
fn fidelity_json_has_the_documented_shape_and_writes_the_report() {
    let dir = tempfile::tempdir().expect("tmp");
    let report = dir.path().join("FIDELITY.md");
    let report_arg = report.to_str().expect("utf-8 path");
    let out = excaval(&[
        "fidelity",
        "--real",
        FIXTURE,
        "--operators",
        "4",
        "--sessions",
        "1",
        "--seed",
        "7",
        "--json",
        "--report",
        report_arg,
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    let inside = v["inside"].as_f64().expect("inside");
    assert!((0.0..=1.0).contains(&inside), "inside {inside}");
    assert_eq!(v["real_sessions"], 2);
    assert_eq!(v["synthetic_sessions"], 4);
    let features = v["features"].as_array().expect("features");
    assert_eq!(features.len(), fidelity::FEATURES.len());
    for f in features {
        assert!(f["name"].is_string(), "{f}");
        assert_eq!(f["real"].as_array().map(Vec::len), Some(2), "{f}");
        assert!(
            f["synthetic_p5"].as_f64() <= f["synthetic_p95"].as_f64(),
            "{f}"
        );
        let r = f["real_inside"].as_f64().expect("real_inside");
        assert!((0.0..=1.0).contains(&r), "{f}");
        let ks = f["ks"].as_f64().expect("ks");
        assert!((0.0..=1.0).contains(&ks), "{f}");
    }
    // The diagnostics come beside the features, in their order; the
    // fixture records no `Bucket Height`, so its bucket diagnostics are
    // undefined (null), not zero, while the engine's are read.
    let diagnostics = v["diagnostics"].as_array().expect("diagnostics");
    let names: Vec<&str> = diagnostics
        .iter()
        .filter_map(|d| d["name"].as_str())
        .collect();
    let expected: Vec<&str> = fidelity::DIAGNOSTICS.iter().map(|d| d.name).collect();
    assert_eq!(names, expected);
    for d in diagnostics {
        let real = d["real"].as_array().expect("real");
        let name = d["name"].as_str().unwrap_or_default();
        if name == "early_infractions" {
            // A share where the session has infractions, else undefined.
            assert!(
                real.iter()
                    .all(|x| x.is_null() || x.as_f64().is_some_and(|v| (0.0..=1.0).contains(&v))),
                "{d}"
            );
            continue;
        }
        if name == "after_last_goal" || name == "lift_paths_ratio" {
            // Defined only where a session met every goal; never negative.
            assert!(
                real.iter()
                    .all(|x| x.is_null() || x.as_f64().is_some_and(|v| v >= 0.0)),
                "{d}"
            );
            continue;
        }
        let bucket = name.starts_with("bucket_") || name == "moving_share";
        assert!(real.iter().all(|x| x.is_null() == bucket), "{d}");
    }
    let relations = v["relations"].as_array().expect("relations");
    assert_eq!(relations.len(), fidelity::RELATIONS.len());
    for r in relations {
        assert!(r["name"].is_string() && r.get("real").is_some() && r.get("synthetic").is_some());
    }
    // Per session, the features it misses agree with its share inside.
    let sessions = v["sessions"].as_array().expect("sessions");
    assert_eq!(sessions.len(), 2);
    for s in sessions {
        let outside = s["outside"].as_array().expect("outside");
        let share = 1.0 - outside.len() as f64 / fidelity::FEATURES.len() as f64;
        assert!(
            (s["inside"].as_f64().expect("inside") - share).abs() < 1e-12,
            "{s}"
        );
        for name in outside {
            let name = name.as_str().expect("a name");
            assert!(fidelity::FEATURES.iter().any(|f| f.name == name), "{name}");
        }
    }
    // The faithful-population reference: 2 of the 4 operators held out
    // per draw, the other 2 (one session each) the synthetic side.
    let null = &v["null"];
    assert_eq!(null["draws"], 1000, "{null}");
    assert_eq!(
        (
            null["held_out"].as_u64(),
            null["reference_sessions"].as_u64()
        ),
        (Some(2), Some(2))
    );
    for f in null["features"].as_array().expect("null features") {
        let p = f["ks_p_value"].as_f64().expect("a p-value");
        assert!(p > 0.0 && p <= 1.0, "{f}");
    }
    assert_eq!(null["sessions"].as_array().map(Vec::len), Some(2));
    assert_eq!(
        null["relations"].as_array().map(Vec::len),
        Some(fidelity::RELATIONS.len())
    );
    let md = std::fs::read_to_string(&report).expect("the report");
    assert!(md.contains("| session | inside | outside | p |"), "{md}");
    assert!(
        md.contains("## What a faithful population would score"),
        "{md}"
    );
    assert!(md.contains("--null-draws 1000"), "{md}");
    assert!(md.contains("## Features") && md.contains("fidelity/features.svg"));
    assert!(
        md.contains("## Diagnostics") && md.contains("| `torque_p99` |"),
        "{md}"
    );
    let plots = dir.path().join("fidelity");
    for name in [
        "features.svg",
        "diagnostics.svg",
        "fuel_avg_vs_power_avg.svg",
    ] {
        let svg = std::fs::read_to_string(plots.join(name)).expect("a plot");
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    }
}

#[test]
fn fidelity_on_bad_input_exits_1_with_a_clear_message() {
    let missing = excaval(&["fidelity", "--real", "/nonexistent/sessions.csv"]);
    assert_eq!(missing.status.code(), Some(1));
    let err = String::from_utf8_lossy(&missing.stderr);
    assert!(err.contains("/nonexistent/sessions.csv"), "{err}");

    // The reference holds out one operator per real session: with as many
    // operators as real sessions none is left, said as such; without the
    // reference the same population compares.
    let few = [
        "fidelity",
        "--real",
        FIXTURE,
        "--operators",
        "2",
        "--sessions",
        "1",
    ];
    let refused = excaval(&few);
    assert_eq!(refused.status.code(), Some(1));
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(
        err.contains("needs more operators") && err.contains("--null-draws 0"),
        "{err}"
    );
    let without = excaval(&[&few[..], &["--null-draws", "0", "--json"]].concat());
    assert!(
        without.status.success(),
        "{}",
        String::from_utf8_lossy(&without.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&without.stdout).expect("JSON");
    assert!(v.get("null").is_none(), "{v}");

    let no_engine = excaval(&["fidelity", "--real", NO_ENGINE, "--operators", "1"]);
    assert_eq!(no_engine.status.code(), Some(1));
    let err = String::from_utf8_lossy(&no_engine.stderr);
    assert!(
        err.contains("wide.csv") && err.contains("Engine RPM (%)"),
        "{err}"
    );
}
