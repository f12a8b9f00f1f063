//! One source for every fact: the expert rule, the expert ranges, the
//! rated power and the frame rates reach the pages from the server
//! (`/api/config`), and reports use the same ranges.

use serde_json::Value;

use crate::common::{get, start_server, TOKEN};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn pages_reports_and_the_scorer_share_one_rule_and_one_set_of_ranges() {
    let t = start_server().await;
    let (status, body) = get(&t.url("/api/config"), None).await;
    assert_eq!(status, 200, "public: no secrets");
    let config: Value = serde_json::from_str(&body).expect("json");
    assert_eq!(config["expert_rule"]["requires_completion"], true);
    assert_eq!(config["expert_rule"]["expert_above"], -25.0);
    assert_eq!(
        config["rated_power_w"],
        excaval::SimConfig::default().engine.power_reference
    );
    assert_eq!(config["score_hz"], 10.0);
    // The ranges are the committed scorer's manifest's.
    let manifest: Value = serde_json::from_str(
        &std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/models/manifest.json"))
            .expect("manifest"),
    )
    .expect("json");
    let features = manifest["dynamics"]["features"]
        .as_array()
        .expect("features");
    let ranges = config["expert_ranges"].as_array().expect("ranges");
    assert_eq!(ranges.len(), features.len());
    for (r, (f, m)) in ranges.iter().zip(
        features.iter().zip(
            manifest["dynamics"]["expert_range"]
                .as_array()
                .expect("range"),
        ),
    ) {
        assert_eq!(&r["metric"], f);
        assert_eq!((&r["low"], &r["high"]), (&m[0], &m[1]));
        assert_eq!(r["source"], "training experts");
    }
    assert_eq!(
        manifest["expert_rule"], config["expert_rule"],
        "the models learned the same rule"
    );

    // A stored session's report judges its averages against the same ranges.
    let cfg = excaval::scripted_clients::DriveConfig {
        url: t.ws(),
        style: excaval::operators::Style::Aggressive,
        sessions: 1,
        seed: 2,
        timeout: std::time::Duration::from_secs(300),
        trainee: None,
        credential: None,
        policy: None,
    };
    let done = excaval::scripted_clients::run(&cfg).await.expect("driven");
    t.server_flush().await;
    let (_, report) = get(
        &t.url(&format!("/api/sessions/{}", done[0].session_id)),
        Some(TOKEN),
    )
    .await;
    let report: Value = serde_json::from_str(&report).expect("json");
    for r in ranges {
        let e = &report["engine"][r["metric"].as_str().expect("name")];
        assert_eq!(e["expert_range"], serde_json::json!([r["low"], r["high"]]));
    }
    t.server.stop().await.expect("stops");
}

#[test]
fn the_pages_hard_code_no_rule_no_range_and_no_rated_power() {
    for page in ["index.html", "hud.js", "instructor.html", "instructor.js"] {
        let text = std::fs::read_to_string(format!("{}/static/{page}", env!("CARGO_MANIFEST_DIR")))
            .expect("page");
        for fact in ["−25", "-25", "110000", "110 kW", "24–34", "10–20", "3–5"] {
            assert!(!text.contains(fact), "static/{page} hard-codes {fact}");
        }
    }
}
