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
