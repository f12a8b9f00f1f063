//! The live server end to end: real server on an ephemeral port, real
//! WebSocket clients, real SQLite.

use std::time::Duration;

use excaval::operators::Style;
use excaval::scripted_clients::{self, DriveConfig};
use futures_util::{SinkExt, StreamExt};
use serde_json::Value;
use tokio_tungstenite::tungstenite::Message;

use crate::common::{get, start_server, TOKEN};

type Ws =
    tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

async fn connect(url: &str) -> Ws {
    tokio_tungstenite::connect_async(url)
        .await
        .expect("connects")
        .0
}

async fn say(ws: &mut Ws, v: Value) {
    ws.send(Message::Text(v.to_string().into()))
        .await
        .expect("send");
}

/// Next server message of `kind`, skipping others; None when closed.
async fn next_of(ws: &mut Ws, kind: &str) -> Option<Value> {
    loop {
        let m = tokio::time::timeout(Duration::from_secs(20), ws.next())
            .await
            .ok()??
            .ok()?;
        if let Message::Text(t) = m {
            let v: Value = serde_json::from_str(&t).expect("server sends JSON");
            if v["type"] == kind {
                return Some(v);
            }
        }
    }
}

fn hello(trainee: &str, seed: u64) -> Value {
    serde_json::json!({"v":1,"type":"hello","trainee_id":trainee,"name":"Test Trainee","exercise":"arc_swipe","seed":seed})
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_scripted_session_runs_to_its_end_and_its_report_is_stored_and_survives_a_restart() {
    let t = start_server().await;
    let cfg = DriveConfig {
        url: t.ws(),
        style: Style::Smooth,
        sessions: 1,
        seed: 3,
        timeout: Duration::from_secs(300),
        trainee: None,
        credential: None,
        policy: None,
    };
    let done = scripted_clients::run(&cfg).await.expect("driven");
    assert_eq!(done[0].status, "completed");
    assert_eq!(done[0].score, 0.0);
    let id = done[0].session_id.clone();
    t.server_flush().await;

    let (status, body) = get(&t.url(&format!("/api/sessions/{id}")), Some(TOKEN)).await;
    assert_eq!(status, 200, "{body}");
    let report: Value = serde_json::from_str(&body).expect("json");
    assert_eq!(report["session"]["status"], "completed");
    assert_eq!(report["rubric"]["total"], 0.0);
    assert_eq!(report["rubric"]["expert"], true);
    assert_eq!(report["goals"], 11.0);
    let passed = report["events"]
        .as_array()
        .expect("events")
        .iter()
        .filter(|e| e["detail"]["event"]["kind"] == "gate_passed")
        .count();
    // Eleven goals: the start and ten gates.
    assert_eq!(passed, 10);
    let n = report["series"]["time"].as_array().expect("series").len() as u64;
    let steps = done[0].steps;
    assert!(
        n >= steps / 6 && n <= steps / 6 + 2,
        "{n} samples for {steps} steps at 10 Hz"
    );
    // Judged against the one set of expert ranges (the scorer's).
    let torque = &report["engine"]["Engine Torque Average"];
    let (v, lo, hi) = (
        torque["value"].as_f64().expect("value"),
        torque["expert_range"][0].as_f64().expect("low"),
        torque["expert_range"][1].as_f64().expect("high"),
    );
    let verdict = if v < lo {
        "below"
    } else if v > hi {
        "above"
    } else {
        "within"
    };
    assert_eq!(torque["verdict"], verdict);
    assert_eq!(torque["source"], "training experts");

    let (status, csv) = get(&t.url(&format!("/api/sessions/{id}/csv")), Some(TOKEN)).await;
    assert_eq!(status, 200);
    let mut lines = csv.lines();
    assert!(lines
        .next()
        .expect("header")
        .starts_with("Session id,Time Step,Number of poles touched"));
    assert_eq!(lines.count() as u64, n);

    // Restart on the same database: the report reads back the same.
    let dir = t.dir;
    t.server.stop().await.expect("stops");
    let again = excaval::server::Server::start(crate::common::serve_config(dir.path()))
        .await
        .expect("restarts");
    let (status, body2) = get(
        &format!("http://{}/api/sessions/{id}", again.addr),
        Some(TOKEN),
    )
    .await;
    assert_eq!(status, 200);
    let report2: Value = serde_json::from_str(&body2).expect("json");
    assert_eq!(report2["series"], report["series"]);
    assert_eq!(report2["events"], report["events"]);
    again.stop().await.expect("stops");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_input_gets_errors_and_the_session_goes_on() {
    let t = start_server().await;
    let mut ws = connect(&t.ws()).await;
    // Before hello: anything else is an error, not a session.
    say(&mut ws, serde_json::json!({"v":1,"type":"pause"})).await;
    assert_eq!(
        next_of(&mut ws, "error").await.expect("error")["code"],
        "expected_hello"
    );
    say(&mut ws, hello("bad-input", 1)).await;
    let welcome = next_of(&mut ws, "welcome").await.expect("welcome");
    let id = welcome["session_id"].as_str().expect("id").to_string();

    let cases: [(String, &str); 6] = [
        ("{not json".into(), "malformed"),
        (r#"{"v":1,"type":"setpiont","seq":1}"#.into(), "malformed"),
        (
            r#"{"v":1,"type":"setpoints","seq":"one","swing":0,"boom":0,"stick":0,"bucket":0}"#
                .into(),
            "malformed",
        ),
        (
            r#"{"v":1,"type":"setpoints","seq":1,"swing":NaN,"boom":0,"stick":0,"bucket":0}"#
                .into(),
            "malformed",
        ),
        (r#"{"v":7,"type":"pause"}"#.into(), "version"),
        (
            format!(
                r#"{{"v":1,"type":"pause","pad":"{}"}}"#,
                "x".repeat(70 * 1024)
            ),
            "too_large",
        ),
    ];
    for (text, code) in cases {
        ws.send(Message::Text(text.into())).await.expect("send");
        let e = next_of(&mut ws, "error").await.expect("an error message");
        assert_eq!(e["code"], code);
    }
    ws.send(Message::Binary(vec![1, 2, 3].into()))
        .await
        .expect("send");
    assert_eq!(
        next_of(&mut ws, "error").await.expect("error")["code"],
        "malformed"
    );
    // Out-of-range values are clamped by the simulator and counted, not refused.
    say(&mut ws, serde_json::json!({"v":1,"type":"setpoints","seq":1,"swing":5.0,"boom":-9,"stick":0,"bucket":0})).await;
    // A flood: 400 messages at once; one warning, the excess dropped.
    for k in 0..400u64 {
        say(&mut ws, serde_json::json!({"v":1,"type":"setpoints","seq":2 + k,"swing":0,"boom":0,"stick":0,"bucket":0})).await;
    }
    assert_eq!(
        next_of(&mut ws, "error").await.expect("flood warning")["code"],
        "flood"
    );
    // The session is alive: scores keep coming, and it ends on request.
    tokio::time::sleep(Duration::from_millis(1100)).await;
    let score = next_of(&mut ws, "score").await.expect("scores go on");
    assert!(
        score["metrics"]["Setpoints rejected"]
            .as_f64()
            .expect("counter")
            >= 1.0
    );
    say(&mut ws, serde_json::json!({"v":1,"type":"end"})).await;
    let summary = next_of(&mut ws, "summary").await.expect("summary");
    assert_eq!(summary["status"], "ended");
    assert_eq!(
        summary["expert"], false,
        "an unfinished session is not expert, whatever its score"
    );
    // Nothing stored is lost.
    t.server_flush().await;
    let (status, body) = get(&t.url(&format!("/api/sessions/{id}")), Some(TOKEN)).await;
    assert_eq!(status, 200);
    let report: Value = serde_json::from_str(&body).expect("json");
    assert_eq!(report["session"]["status"], "ended");
    assert!(!report["series"]["time"]
        .as_array()
        .expect("series")
        .is_empty());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_quiet_client_keeps_its_setpoints_half_a_second_then_zero() {
    let t = start_server().await;
    let mut ws = connect(&t.ws()).await;
    say(&mut ws, hello("quiet", 1)).await;
    next_of(&mut ws, "welcome").await.expect("welcome");
    // The engine starts 2 s into the session and runs up.
    let started = excaval::SimConfig::default().engine.start_delay + 2.0;
    loop {
        let s = next_of(&mut ws, "state").await.expect("state");
        if s["time"].as_f64().expect("time") > started {
            break;
        }
    }
    say(&mut ws, serde_json::json!({"v":1,"type":"setpoints","seq":1,"swing":0,"boom":0.8,"stick":0,"bucket":0})).await;
    // Moving while the setpoint holds…
    let mut moving = false;
    for _ in 0..12 {
        let s = next_of(&mut ws, "state").await.expect("state");
        moving |= s["joints"][1]["speed"].as_f64().expect("speed") > 0.1;
    }
    assert!(moving, "the boom follows the setpoint");
    // …and still, well after 0.5 s (simulated) of silence.
    let last = loop {
        let s = next_of(&mut ws, "state").await.expect("state");
        if s["time"].as_f64().expect("time") > started + 2.0 {
            break s;
        }
    };
    assert!(
        last["joints"][1]["speed"].as_f64().expect("speed").abs() < 0.02,
        "{}",
        last["joints"]
    );
}

/// Tokens and endpoints one by one are tests/it/rest.rs's (no socket); this
/// is the round trip: the token a live `welcome` hands out reads that
/// session's report over HTTP, and only that one.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_welcome_token_reads_its_own_session_over_http_and_no_other() {
    let t = start_server().await;
    let mut a = connect(&t.ws()).await;
    say(&mut a, hello("alice", 1)).await;
    let wa = next_of(&mut a, "welcome").await.expect("welcome");
    let mut b = connect(&t.ws()).await;
    say(&mut b, hello("bob", 2)).await;
    let wb = next_of(&mut b, "welcome").await.expect("welcome");
    let (ida, toka) = (
        wa["session_id"].as_str().expect("id"),
        wa["session_token"].as_str().expect("token"),
    );
    let idb = wb["session_id"].as_str().expect("id");
    t.server_flush().await;

    for path in [
        format!("/api/sessions/{ida}"),
        format!("/api/sessions/{ida}/csv"),
    ] {
        assert_eq!(get(&t.url(&path), Some(toka)).await.0, 200, "{path}");
    }
    assert_eq!(
        get(&t.url(&format!("/api/sessions/{idb}")), Some(toka))
            .await
            .0,
        403
    );
    assert_eq!(get(&t.url("/api/trainees"), Some(toka)).await.0, 403);
    let (status, body) = get(&t.url("/api/sessions?trainee=bob"), Some(TOKEN)).await;
    assert_eq!(status, 200);
    let bob: Value = serde_json::from_str(&body).expect("json");
    assert_eq!(bob[0]["id"].as_str(), Some(idb));
    assert_eq!(bob[0]["status"], "live");
    // Public: health, metrics (with both sessions live), the document.
    assert_eq!(get(&t.url("/healthz"), None).await, (200, "ok".to_string()));
    let (status, metrics) = get(&t.url("/metrics"), None).await;
    assert_eq!(status, 200);
    assert!(metrics.contains("excaval_live_sessions 2"), "{metrics}");
    let (status, doc) = get(&t.url("/api/openapi.json"), None).await;
    assert_eq!(status, 200);
    assert!(
        serde_json::from_str::<Value>(&doc).expect("json")["paths"]["/api/sessions/{id}/csv"]
            .is_object()
    );
}
