//! The `excaval` binary.

use std::process::Command;

#[test]
fn simulate_json_prints_one_object_with_the_summary() {
    let out = Command::new(env!("CARGO_BIN_EXE_excaval"))
        .args(["simulate", "--operator", "smooth", "--seed", "3", "--json"])
        .output()
        .expect("runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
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
