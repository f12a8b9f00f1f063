//! The `excaval` binary.

use std::process::Command;

use crate::common::{excaval, succeeded};

#[test]
fn simulate_json_prints_one_object_with_the_summary() {
    let out = Command::new(env!("CARGO_BIN_EXE_excaval"))
        .args(["simulate", "--operator", "smooth", "--seed", "3", "--json"])
        .output()
        .expect("runs");
    succeeded(&out);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    assert_eq!(v["operator"], "smooth");
    assert_eq!(v["seed"], 3);
    assert!(v["steps"].as_u64().unwrap_or(0) > 600);
    let summary = v["summary"].as_object().expect("summary object");
    for name in excaval::sim::Metrics::NAMES {
        assert!(summary.contains_key(*name), "missing {name}");
    }
    assert_eq!(
        v["score"].as_f64(),
        summary["Current trainee score at that time"].as_f64()
    );
}

#[test]
fn bad_arguments_fail_with_a_message() {
    let out = Command::new(env!("CARGO_BIN_EXE_excaval"))
        .args(["simulate", "--operator", "reckless"])
        .output()
        .expect("runs");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("reckless"));
}

#[test]
fn a_bad_config_file_names_the_file() {
    let dir = std::env::temp_dir().join(format!("excaval-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp");
    let p = dir.join("bad.json");
    std::fs::write(&p, "{\"dt\": \"fast\"}").expect("write");
    let out = Command::new(env!("CARGO_BIN_EXE_excaval"))
        .args(["simulate", "--config"])
        .arg(&p)
        .output()
        .expect("runs");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("bad.json"));
}

#[test]
fn simulate_operators_prints_one_object_per_session_and_stores_them() {
    let dir = tempfile::tempdir().expect("tmp");
    let db = dir.path().join("pop.db");
    let db_arg = db.to_str().expect("utf-8 path");
    let out = excaval(&[
        "simulate",
        "--operators",
        "3",
        "--sessions",
        "1",
        "--seed",
        "7",
        "--json",
        "--db",
        db_arg,
    ]);
    succeeded(&out);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("a JSON array");
    let arr = v.as_array().expect("array");
    assert_eq!(arr.len(), 3);
    for s in arr {
        assert!(s["operator"].as_str().is_some_and(|o| o.starts_with("op-")));
        assert!(s["skill"]
            .as_f64()
            .is_some_and(|k| (0.0..=1.0).contains(&k)));
        assert!(s["score"]
            .as_f64()
            .is_some_and(|k| (-100.0..=0.0).contains(&k)));
        assert!(s["expert"].is_boolean());
        assert!(s["summary"]["Engine Average Power"].is_number());
    }
    let storage = excaval::storage::Storage::open(&db).expect("db");
    let rows = storage
        .sessions(&excaval::storage::SessionFilter::default())
        .expect("sessions");
    assert_eq!(rows.len(), 3);
    assert!(rows.iter().all(|r| r.source == "synthetic"));
    let c = storage.connect().expect("conn");
    let origin: String = c
        .query_row("SELECT origin FROM sessions LIMIT 1", [], |r| r.get(0))
        .expect("origin");
    let origin: serde_json::Value = serde_json::from_str(&origin).expect("json");
    assert!(origin["profile"]["reaction_delay"].is_number(), "{origin}");
}

#[test]
fn import_and_export_through_the_command_line() {
    let dir = tempfile::tempdir().expect("tmp");
    let db = dir.path().join("x.db");
    let db_arg = db.to_str().expect("utf-8 path");
    let fixture = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/vortex/long.csv");
    let out = excaval(&["import", fixture, "--db", db_arg, "--json"]);
    succeeded(&out);
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    assert_eq!(report[1]["file_score"], -10.0);
    assert_eq!(report[1]["recomputed"], -5.0);
    assert!(String::from_utf8_lossy(&out.stderr).contains("WIND_GUST"));
    let csv = dir.path().join("out.csv");
    let out = excaval(&[
        "export",
        "--session",
        "fx-a",
        "--out",
        csv.to_str().expect("utf-8"),
        "--db",
        db_arg,
    ]);
    succeeded(&out);
    let text = std::fs::read_to_string(&csv).expect("written");
    assert!(text.starts_with("Session id,Time Step,"));
    assert_eq!(text.lines().count(), 6);
    // Unknown session, and a bad file: errors that name them.
    let out = excaval(&[
        "export",
        "--session",
        "nope",
        "--out",
        csv.to_str().expect("utf-8"),
        "--db",
        db_arg,
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no session nope"));
    let bad = dir.path().join("bad.csv");
    std::fs::write(&bad, text.replacen("fx-a,1,", "fx-a,1,x", 1)).expect("write");
    let out = excaval(&["import", bad.to_str().expect("utf-8"), "--db", db_arg]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.csv:3:3:"), "{err}");
}

#[test]
fn bearings_of_a_file_without_the_four_track_pressures_says_what_it_needs() {
    let fixture = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/vortex/wide.csv");
    let out = excaval(&["bearings", "--real", fixture]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("four track ground pressures"), "{err}");
}

/// A session of our own whose arm swings clockwise at 0.05 rad/s from
/// straight ahead, with a goal every 20 s: its pressures put the centre of
/// mass 0.3 m (front–rear) and 0.2 m (left–right) of the total off centre
/// along the arm, the bucket up throughout.
fn swinging_session() -> excaval::vortex::VortexSession {
    use excaval::vortex::bearing::PRESSURE_COLUMNS;
    let mut columns: Vec<String> = excaval::sim::Metrics::NAMES
        .iter()
        .map(|n| n.to_string())
        .collect();
    // The pressures, unless our own metrics carry them already.
    for c in PRESSURE_COLUMNS {
        if !columns.iter().any(|x| x == c) {
            columns.push(c.to_string());
        }
    }
    let at = |name: &str| columns.iter().position(|c| c == name).expect("column");
    let pressure = PRESSURE_COLUMNS.map(at);
    let (height, rpm, goals) = (
        at("Bucket Height"),
        at("Engine RPM (%)"),
        at("Exercise Number of goals met"),
    );
    let rows = (0..100)
        .map(|t| {
            let a = -0.05 * t as f64;
            let (fb, lr) = (0.3 * a.cos(), 0.2 * a.sin());
            let mut r = vec![0.0; columns.len()];
            r[height] = 1.0;
            r[rpm] = 1800.0;
            r[goals] = 1.0 + (t / 20) as f64;
            let q = 60_000.0;
            let loads = [
                q * (1.0 + fb + lr),
                q * (1.0 + fb - lr),
                q * (1.0 - fb + lr),
                q * (1.0 - fb - lr),
            ];
            for (c, load) in pressure.iter().zip(loads) {
                r[*c] = load;
            }
            r
        })
        .collect();
    excaval::vortex::VortexSession {
        id: "swing".into(),
        trainee: None,
        header: Vec::new(),
        file_score: None,
        columns,
        times: (0..100).map(f64::from).collect(),
        rows,
    }
}

#[test]
fn bearings_json_reads_each_goal_of_a_clockwise_swing() {
    let dir = tempfile::tempdir().expect("tmp");
    let file = dir.path().join("swing.csv");
    std::fs::write(&file, excaval::vortex::write_wide(&[swinging_session()])).expect("write");
    let out = excaval(&[
        "bearings",
        "--real",
        file.to_str().expect("utf-8"),
        "--json",
    ]);
    succeeded(&out);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    let goals = v["goals"].as_array().expect("median goals");
    assert_eq!(goals.len(), 5);
    for (k, g) in goals.iter().enumerate() {
        let want = -0.05 * (20 * k) as f64;
        let got = g.as_f64().expect("a bearing");
        assert!((got - want).abs() < 1e-6, "goal {}: {got} ≠ {want}", k + 1);
    }
    let end = v["end"].as_f64().expect("end");
    assert!((end + 0.05 * 99.0).abs() < 1e-6, "{end}");
}

#[test]
fn bearings_needs_a_file_or_simulate_and_not_both() {
    let out = excaval(&["bearings"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--real"), "{err}");
    let fixture = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/vortex/wide.csv");
    let out = excaval(&["bearings", "--real", fixture, "--simulate"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("not both"), "{err}");
    let out = excaval(&["bearings", "--simulate", "--seeds", "0"]);
    assert!(!out.status.success(), "no seeds is no reading");
}

/// Guards `bearings --real` against the environment of the other
/// commands: a configuration exported for `simulate` (`EXCAVAL_SIM_CONFIG`)
/// is unused when a file is read, not an error.
#[test]
fn bearings_of_a_file_ignores_an_exported_simulator_configuration() {
    let fixture = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/vortex/wide.csv");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_excaval"))
        .args(["bearings", "--real", fixture])
        .env("EXCAVAL_SIM_CONFIG", "/nonexistent.json")
        .output()
        .expect("run");
    let err = String::from_utf8_lossy(&out.stderr);
    // The file has no pressures: the error is about the file, not the flag.
    assert!(err.contains("four track ground pressures"), "{err}");
}

/// Guards the reading of our own course (`bearings --simulate`): on the
/// course round the machine with reach gates, the reader sees what it saw
/// on the real paths 2 and 8 — the strength out then in, the bearing
/// hardly moving (docs/SIMULATOR.md, "Built in session 38").
#[test]
fn bearings_simulate_reads_our_reach_gates_as_changes_of_reach_not_of_bearing() {
    let dir = tempfile::tempdir().expect("tmp");
    let file = dir.path().join("reach.json");
    let config = excaval::SimConfig {
        course: excaval::sim::CourseParams::round_with_reach_gates(),
        ..excaval::SimConfig::default()
    };
    std::fs::write(&file, serde_json::to_string(&config).expect("json")).expect("write");
    let simulate = |extra: &[&str]| {
        let config = file.to_str().expect("utf-8");
        let args = ["bearings", "--simulate", "--seeds", "1", "--config", config];
        excaval(&[&args[..], extra].concat())
    };
    let out = simulate(&["--json"]);
    succeeded(&out);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    let at = |key: &str, goal: usize| v[key][goal - 1].as_f64().expect("read at every goal");
    assert_eq!(v["goals"].as_array().map(Vec::len), Some(11));
    // Goal 3 is gate 1 (out), goal 9 gate 7 (in).
    for (from, sign) in [(2, 1.0), (8, -1.0)] {
        let change = (at("strengths", from + 1) - at("strengths", from)) * sign;
        assert!(change > 0.3, "path {from}: strength changed {change}");
        let swing = (at("goals", from + 1) - at("goals", from)).abs();
        assert!(swing < 0.35, "path {from}: swung {swing} rad");
    }
    // The table says how far the reader is from our gates as laid.
    let out = simulate(&[]);
    succeeded(&out);
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(
        table.contains("reader vs our gates as laid: 10 gates read"),
        "{table}"
    );
}
