//! Imported Vortex sessions as an instructor reads them: the file's own
//! score beside ours, and the events the counters' rises imply, at their
//! time steps (tests/data/vortex/README.md, `rises.csv`).

use serde_json::Value;

use crate::common::TestApp;

const RISES: &str = include_str!("../data/vortex/rises.csv");

/// Import `text` (a wide file) into `app`'s database.
fn import(app: &TestApp, text: &str) -> Vec<excaval::vortex::ImportedSession> {
    let read = excaval::vortex::read(text, "rises.csv", Some(excaval::vortex::Layout::Wide))
        .expect("reads");
    excaval::vortex::store_imported(
        &app.state.storage,
        &read.sessions,
        "rises.csv",
        &excaval::Rubric::arc_swipe(),
    )
    .expect("stored")
}

/// An event of a report as `(step, time, kind, what)`, `what` being the
/// infraction or the exercise event's kind.
fn event(e: &Value) -> (i64, f64, String, String) {
    let d = &e["detail"];
    let what = d["infraction"]
        .as_str()
        .or_else(|| d["event"]["kind"].as_str())
        .unwrap_or_default();
    (
        e["step"].as_i64().expect("step"),
        e["time"].as_f64().expect("time"),
        e["kind"].as_str().expect("kind").to_string(),
        what.to_string(),
    )
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_imported_report_shows_the_files_score_beside_ours_with_the_difference_named() {
    let app = TestApp::new();
    let imported = import(&app, RISES);
    assert_eq!(
        (imported[0].file_score, imported[0].recomputed),
        (Some(-31.0), -21.0)
    );
    let report = app.get_json("/api/sessions/fx-rises").await;
    assert_eq!(report["rubric"]["total"], -21.0, "ours");
    let file = &report["file_score"];
    assert_eq!(file["score"], -31.0, "the file's own");
    assert_eq!(file["difference"], -10.0);
    let not_judged: Vec<&str> = file["not_judged"]
        .as_array()
        .expect("not judged")
        .iter()
        .filter_map(Value::as_str)
        .collect();
    assert_eq!(not_judged, imported[0].not_judged, "the importer's list");
    assert!(
        not_judged.contains(&"Average score per path"),
        "{not_judged:?}"
    );
    assert_eq!(report["summary"]["file_score"], -31.0, "stored with it");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_imported_report_lists_one_event_per_counter_rise_at_its_time_step() {
    let app = TestApp::new();
    let imported = import(&app, RISES);
    assert_eq!(imported[0].events, 9);
    let report = app.get_json("/api/sessions/fx-rises").await;
    let events: Vec<_> = report["events"]
        .as_array()
        .expect("events")
        .iter()
        .map(event)
        .collect();
    let e = |step, time, kind: &str, what: &str| (step, time, kind.to_string(), what.to_string());
    assert_eq!(
        events,
        [
            e(1, 1.5, "infraction", "pole_touched"),
            e(1, 1.5, "infraction", "pole_touched"),
            e(1, 1.5, "exercise", "gate_passed"),
            e(2, 3.0, "infraction", "equipment_collision"),
            e(2, 3.0, "infraction", "environment_collision"),
            e(3, 4.5, "infraction", "pole_fell"),
            e(3, 4.5, "infraction", "ball_knocked"),
            e(3, 4.5, "exercise", "arc_restarted"),
            e(4, 6.0, "exercise", "gate_passed"),
        ]
    );
    // The goals met in order are the gates passed.
    let gates: Vec<i64> = report["events"]
        .as_array()
        .expect("events")
        .iter()
        .filter_map(|e| e["detail"]["event"]["gate"].as_i64())
        .collect();
    assert_eq!(gates, [0, 1]);
    // The timeline's steps are the stored samples'.
    assert_eq!(
        report["series"]["time"],
        serde_json::json!([0.0, 1.5, 3.0, 4.5, 6.0])
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_live_or_synthetic_report_has_no_file_score() {
    let app = TestApp::new();
    let config = excaval::operators::population::PopulationConfig {
        operators: 1,
        threads: 1,
        ..Default::default()
    };
    let pop = excaval::operators::population::run(&config, &|_, _| {}).expect("runs");
    excaval::operators::population::store(&app.state.storage, &pop, config.seed).expect("stored");
    let id = pop[0].session_id(config.seed);
    let report = app.get_json(&format!("/api/sessions/{id}")).await;
    assert!(report["file_score"].is_null());
    assert!(report["summary"].get("file_score").is_none());
}
