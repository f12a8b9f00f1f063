//! The learned scores where users see them: live `score` frames and the
//! summary, stored scores, reports, a rubric-only server, and the server's
//! refusal to start without its models (the scoring endpoint is
//! tests/it/rest.rs's, without a socket).

use std::time::Duration;

use excaval::operators::Style;
use excaval::scripted_clients::{self, DriveConfig};
use serde_json::Value;

use crate::common::{excaval, get, post, serve_config, start_server, succeeded, TOKEN};

const WIDE: &str = include_str!("../data/vortex/wide.csv");

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_live_session_streams_learned_scores_and_its_report_has_them() {
    let t = start_server().await;
    let cfg = DriveConfig {
        url: t.ws(),
        style: Style::Smooth,
        sessions: 1,
        seed: 4,
        timeout: Duration::from_secs(300),
        trainee: None,
        credential: None,
        policy: None,
    };
    let done = scripted_clients::run(&cfg).await.expect("driven");
    let learned = done[0]
        .learned
        .clone()
        .expect("summary carries learned scores");
    // About one model point per simulated second, each carried by the
    // following score frames.
    assert!(learned.points >= 50, "{learned:?}");
    assert!(done[0].learned_frames > 400, "{}", done[0].learned_frames);
    // An expert by the rubric; the dynamic score spreads since #14 (the
    // test split's experts average 85.6, the smooth operator scores in the
    // 70s).
    assert!(
        learned.dynamic >= 65.0 && learned.safety >= 80.0,
        "an expert: {learned:?}"
    );
    let id = done[0].session_id.clone();
    t.server_flush().await;
    let (status, body) = get(&t.url(&format!("/api/sessions/{id}")), Some(TOKEN)).await;
    assert_eq!(status, 200, "{body}");
    let report: Value = serde_json::from_str(&body).expect("json");
    let steps = report["learned"]["steps"]
        .as_array()
        .expect("learned steps");
    assert_eq!(steps.len(), learned.points);
    assert_eq!(report["learned"]["dynamic"].as_f64(), Some(learned.dynamic));
    assert!(report["summary"]["learned"]["learned"].is_number());
    let stored = report["scores"].as_array().expect("scores");
    assert!(stored.iter().filter(|s| s["dynamic"].is_number()).count() > 400);
    // The pages are told which models score (issue #14 §2).
    let (status, body) = get(&t.url("/api/config"), None).await;
    assert_eq!(status, 200, "{body}");
    let config: Value = serde_json::from_str(&body).expect("json");
    let m = &config["scorer"];
    assert_eq!(m["window"].as_u64(), Some(32), "{config}");
    assert_eq!(m["reference"], "expert");
    assert!(m["configuration"].is_string() && m["dynamic_features"].is_array());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_rubric_only_server_says_it_has_no_scorer() {
    let dir = tempfile::tempdir().expect("tmp");
    let mut config = serve_config(dir.path());
    config.live.scorer = None;
    let server = excaval::server::Server::start(config)
        .await
        .expect("starts");
    let url = format!("http://{}/api/score", server.addr);
    let (status, body) = post(&url, Some(TOKEN), WIDE.to_string()).await;
    assert_eq!(status, 503, "{body}");
    assert!(body.contains("no_scorer"));
    let cfg = DriveConfig {
        url: format!("ws://{}/ws", server.addr),
        style: Style::Aggressive,
        sessions: 1,
        seed: 1,
        timeout: Duration::from_secs(300),
        trainee: None,
        credential: None,
        policy: None,
    };
    let (status, body) = get(&format!("http://{}/api/config", server.addr), None).await;
    assert_eq!(status, 200, "{body}");
    assert!(serde_json::from_str::<Value>(&body).expect("json")["scorer"].is_null());
    let done = scripted_clients::run(&cfg).await.expect("driven");
    assert!(done[0].learned.is_none());
    assert_eq!(done[0].learned_frames, 0);
    server.stop().await.expect("stops");
}

#[test]
fn serve_refuses_to_start_without_its_models() {
    let dir = tempfile::tempdir().expect("tmp");
    let path = |p: &str| dir.path().join(p).to_string_lossy().into_owned();
    let (models, db) = (path("no-models"), path("x.db"));
    let out = excaval(&[
        "serve",
        "--addr",
        "127.0.0.1:0",
        "--models",
        &models,
        "--db",
        &db,
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("no-models/manifest.json") && err.contains("--rubric-only"),
        "{err}"
    );
}

#[test]
fn score_and_evaluate_on_the_command_line() {
    let fixture = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/vortex/wide.csv");
    let out = excaval(&["score", fixture, "--json"]);
    succeeded(&out);
    let v: Value = serde_json::from_slice(&out.stdout).expect("json");
    assert_eq!(v.as_array().map(Vec::len), Some(2));
    assert_eq!(v[0]["session"], "fx-a");
    assert!(v[0]["dynamic"].is_number() && v[0]["safety"].is_number() && v[0]["rubric"] == -6.0);
    // Every row names the model configuration that scored it.
    assert!(
        v[0]["model"]
            .as_str()
            .is_some_and(|m| m.contains("features (") && m.contains("sha256:")),
        "{v}"
    );
    // On a file every session counts; with two sessions the output says
    // why AUROC says little.
    let out = excaval(&["evaluate", "--data", fixture, "--json"]);
    succeeded(&out);
    let f: Value = serde_json::from_slice(&out.stdout).expect("json");
    assert_eq!(
        (f["n_sessions"].as_u64(), f["trained_on"].as_u64()),
        (Some(2), Some(0))
    );
    assert!(
        f["note"].as_str().is_some_and(|n| n.contains("expert")),
        "{f}"
    );
    // The committed models on the test split of their population: the
    // operators of the train and tune splits are left out. Since the
    // Vortex engine and population (#13) engine load no longer marks
    // skill, and the paper's cumulative-average features with it (issue
    // #14): the safety model carries the ranking. These bounds guard what
    // the committed models measure (models/README.md), not #14's goals.
    let out = excaval(&["evaluate", "--json"]);
    succeeded(&out);
    let v: Value = serde_json::from_slice(&out.stdout).expect("json");
    let manifest: Value = serde_json::from_str(
        &std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/models/manifest.json"))
            .expect("manifest"),
    )
    .expect("json");
    let split = |name: &str| {
        manifest["training"]["splits"][name]
            .as_array()
            .map(Vec::len)
            .expect("split")
    };
    assert_eq!(v["n_sessions"].as_u64(), Some(3 * split("test") as u64));
    assert_eq!(
        v["trained_on"].as_u64(),
        Some(3 * (split("train") + split("tune")) as u64),
        "the train and tune splits' sessions (3 each) are left out"
    );
    assert!(v["n_experts"].as_u64().expect("experts") >= 8);
    let auroc = v["auroc"].as_f64().expect("auroc");
    let rho = v["spearman"].as_f64().expect("spearman");
    assert!(auroc >= 0.65, "AUROC {auroc}");
    assert!(rho >= 0.5, "Spearman {rho}");
    let ci = v["spearman_ci"].as_array().expect("interval");
    let (lo, hi) = (ci[0].as_f64().expect("lo"), ci[1].as_f64().expect("hi"));
    assert!(lo < rho && rho < hi, "{lo} < {rho} < {hi}");
    // The dynamic score is alive (#14: it was ≈ 100 for every session when
    // its latent collapsed) and does not rank against the rubric.
    let spread = v["dynamic_spread"].as_f64().expect("spread");
    assert!(
        spread >= 20.0,
        "dynamic session scores spread {spread} points"
    );
    let dyn_rho = v["spearman_dynamic"].as_f64().expect("dynamic rho");
    assert!(dyn_rho > 0.0, "dynamic Spearman {dyn_rho}");
    // Regression guard (#14 §2): the dynamic score carries skill after the
    // first minute, when the session averages have settled (measured: ρ
    // 0.875, spread 94.6 points; the paper's configuration: −0.09, 0.0).
    let later_rho = v["spearman_dynamic_after_first_minute"]
        .as_f64()
        .expect("dynamic rho after the first minute");
    let later_spread = v["dynamic_after_first_minute_spread"]
        .as_f64()
        .expect("spread after the first minute");
    assert!(
        later_rho > 0.0 && later_spread >= 20.0,
        "after the first minute: dynamic Spearman {later_rho}, spread {later_spread}"
    );
    // The per-step KL percentiles are reported, finite, in nats (a KL is
    // never negative).
    let kl: Vec<f64> = v["kl_dynamic_steps"]
        .as_array()
        .expect("KL percentiles")
        .iter()
        .filter_map(Value::as_f64)
        .collect();
    assert!(
        kl.len() == 3 && kl.iter().all(|k| k.is_finite() && *k >= 0.0),
        "{kl:?}"
    );
    // Regression guard (#14 §2, "its latent has not collapsed"): with free
    // bits the dynamics posterior carries the window, so p_E lies away from
    // the prior and the steps' KL to it is not ≈ 0 (collapsed, p_E's KL to
    // N(0, I) read ≈ 1e-4 nats and the median step 1.2e-2).
    let divergence = v["dynamic_reference_divergence"]
        .as_f64()
        .expect("p_E's KL to the prior");
    assert!(divergence >= 0.5, "p_E's KL to N(0, I): {divergence} nats");
    assert!(kl[1] >= 0.1, "median per-step dynamics KL {} nats", kl[1]);
    // The paper's configuration on the same sessions, side by side.
    let paper = &v["paper"];
    for key in [
        "auroc",
        "spearman",
        "spearman_ci",
        "n_sessions",
        "n_experts",
        "model",
    ] {
        assert!(!paper[key].is_null(), "paper.{key}: {paper}");
    }
    assert_eq!(paper["n_sessions"], v["n_sessions"]);
    assert_eq!(paper["model"]["reference"], "prior");
    assert_eq!(paper["dynamic_reference_divergence"].as_f64(), Some(0.0));
    assert_eq!(paper["model"]["configuration"], "paper");
}

/// Guards the committed models against silent simulator changes: the
/// population `make models` trains on, regenerated by today's simulator,
/// must hash to the fingerprint in the manifest. A physics or operator
/// change that moves one bit fails here: retrain (`make models`) with it.
#[test]
fn the_committed_models_were_trained_on_the_population_the_simulator_makes_today() {
    use sha2::Digest;
    let dir = tempfile::tempdir().expect("tmp");
    let db = dir.path().join("population.db");
    let csv = dir.path().join("population.csv");
    let (db_arg, csv_arg) = (db.to_str().expect("utf-8"), csv.to_str().expect("utf-8"));
    // The same commands as the Makefile's `models` target.
    let simulate = [
        "simulate",
        "--operators",
        "40",
        "--sessions",
        "3",
        "--seed",
        "7",
        "--misjudgement",
        "0",
    ];
    succeeded(&excaval(&[&simulate[..], &["--db", db_arg]].concat()));
    succeeded(&excaval(&[
        "export", "--all", "--db", db_arg, "--out", csv_arg,
    ]));
    let digest = sha2::Sha256::digest(std::fs::read(&csv).expect("csv"));
    let hex: String = digest.iter().map(|b| format!("{b:02x}")).collect();
    // Ours and the paper's configuration beside them.
    for folder in ["models", "models/paper"] {
        let path = format!("{}/{folder}/manifest.json", env!("CARGO_MANIFEST_DIR"));
        let manifest: Value =
            serde_json::from_str(&std::fs::read_to_string(&path).expect("manifest")).expect("json");
        assert_eq!(
            manifest["training"]["fingerprint"].as_str(),
            Some(format!("sha256:{hex}").as_str()),
            "{path}: the population differs from the one the models were trained on"
        );
    }
}
