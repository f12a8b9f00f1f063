//! The WebSocket logic over in-memory channels: no network, same code.

use std::convert::Infallible;
use std::sync::atomic::Ordering;
use std::time::Duration;

use axum::extract::ws::Message;
use excaval::api::admission::Admission;
use excaval::api::ws;
use excaval::live::{Hub, LiveConfig};
use excaval::storage::{Storage, Writer};
use futures_channel::mpsc;
use futures_util::{SinkExt, StreamExt};
use serde_json::Value;

fn hub(dir: &std::path::Path) -> (Hub, Storage, Writer) {
    let storage = Storage::open(&dir.join("ws.db")).expect("db");
    let writer = Writer::start(&storage).expect("writer");
    let hub = Hub::start(
        LiveConfig {
            workers: 1,
            speedup: 8.0,
            ..LiveConfig::default()
        },
        writer.clone(),
    );
    (hub, storage, writer)
}

fn text(v: Value) -> Result<Message, Infallible> {
    Ok(Message::Text(v.to_string().into()))
}

type ToServer = mpsc::Sender<Result<Message, Infallible>>;
type FromServer = mpsc::Receiver<Message>;

/// `ws::serve` on in-memory channels, after a `hello` from `trainee` on `seed`.
async fn open_session(
    hub: Hub,
    trainee: &str,
    seed: u64,
) -> (ToServer, FromServer, tokio::task::JoinHandle<()>) {
    let (mut to_server, server_in) = mpsc::channel::<Result<Message, Infallible>>(64);
    let (server_out, from_server) = mpsc::channel::<Message>(64);
    let task = tokio::spawn(ws::serve(server_out, server_in, hub, Admission::everyone()));
    let hello = serde_json::json!({"v":1,"type":"hello","trainee_id":trainee,"name":trainee,"exercise":"arc_swipe","seed":seed});
    to_server.send(text(hello)).await.expect("send");
    (to_server, from_server, task)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn serve_runs_a_session_over_channels() {
    let dir = tempfile::tempdir().expect("tmp");
    let (hub, storage, writer) = hub(dir.path());
    let (mut to_server, mut from_server, task) = open_session(hub, "chan", 2).await;
    let mut kinds = Vec::new();
    let mut id = String::new();
    while let Some(m) = from_server.next().await {
        match m {
            Message::Text(t) => {
                let v: Value = serde_json::from_str(&t).expect("json");
                let kind = v["type"].as_str().unwrap_or("").to_string();
                if kind == "welcome" {
                    id = v["session_id"].as_str().expect("id").to_string();
                }
                if kind == "state" && !kinds.contains(&"state".to_string()) {
                    to_server
                        .send(text(serde_json::json!({"v":1,"type":"end"})))
                        .await
                        .expect("send");
                }
                kinds.push(kind);
            }
            Message::Close(frame) => {
                assert_eq!(frame.expect("a close frame").code, ws::close::NORMAL);
                break;
            }
            _ => {}
        }
    }
    drop(to_server);
    tokio::time::timeout(Duration::from_secs(5), task)
        .await
        .expect("serve returns")
        .expect("no panic");
    assert_eq!(kinds.first().map(String::as_str), Some("welcome"));
    assert_eq!(kinds.last().map(String::as_str), Some("summary"));
    assert!(kinds.iter().any(|k| k == "state"));
    writer.flush().expect("flush");
    let row = storage.session(&id).expect("query").expect("stored");
    assert_eq!(row.status, "ended");
}

#[tokio::test(flavor = "current_thread", start_paused = true)]
async fn no_hello_in_time_is_an_error_and_a_policy_close() {
    let dir = tempfile::tempdir().expect("tmp");
    let (hub, _storage, _writer) = hub(dir.path());
    let (_to_server, server_in) = mpsc::channel::<Result<Message, Infallible>>(4);
    let (server_out, mut from_server) = mpsc::channel::<Message>(4);
    let task = tokio::spawn(ws::serve(server_out, server_in, hub, Admission::everyone()));
    let first = from_server.next().await.expect("a message");
    let Message::Text(t) = first else {
        panic!("expected an error message, got {first:?}")
    };
    assert_eq!(
        serde_json::from_str::<Value>(&t).expect("json")["code"],
        "timeout"
    );
    let Some(Message::Close(Some(frame))) = from_server.next().await else {
        panic!("expected a close")
    };
    assert_eq!(frame.code, ws::close::POLICY);
    task.await.expect("no panic");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn restart_ends_the_attempt_and_opens_a_new_session_on_the_same_course() {
    let dir = tempfile::tempdir().expect("tmp");
    let (hub, storage, writer) = hub(dir.path());
    let (mut to_server, mut from_server, task) = open_session(hub, "again", 9).await;
    let mut welcomes = Vec::new();
    let mut summaries = Vec::new();
    while let Some(m) = from_server.next().await {
        let Message::Text(t) = m else { continue };
        let v: Value = serde_json::from_str(&t).expect("json");
        match v["type"].as_str() {
            Some("welcome") => {
                welcomes.push(v.clone());
                let next = if welcomes.len() == 1 {
                    "restart"
                } else {
                    "end"
                };
                to_server
                    .send(text(serde_json::json!({"v":1,"type":next})))
                    .await
                    .expect("send");
            }
            Some("summary") => {
                summaries.push(v.clone());
                if summaries.len() == 2 {
                    break;
                }
            }
            _ => {}
        }
    }
    drop(to_server);
    let _ = tokio::time::timeout(Duration::from_secs(5), task).await;
    assert_eq!(welcomes.len(), 2);
    assert_eq!(welcomes[0]["seed"], welcomes[1]["seed"]);
    assert_eq!(welcomes[0]["course"], welcomes[1]["course"]);
    assert_ne!(welcomes[0]["session_id"], welcomes[1]["session_id"]);
    assert!(summaries.iter().all(|s| s["status"] == "ended"));
    writer.flush().expect("flush");
    for w in &welcomes {
        let id = w["session_id"].as_str().expect("id");
        assert_eq!(
            storage.session(id).expect("query").expect("stored").status,
            "ended"
        );
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_stalled_client_ends_its_own_session_and_never_slows_another() {
    let dir = tempfile::tempdir().expect("tmp");
    let storage = Storage::open(&dir.path().join("ws.db")).expect("db");
    let writer = Writer::start(&storage).expect("writer");
    let hub = Hub::start(
        LiveConfig {
            workers: 1,
            speedup: 8.0,
            reliable_capacity: 16,
            ..LiveConfig::default()
        },
        writer.clone(),
    );
    let hello = |who: &str| {
        text(
            serde_json::json!({"v":1,"type":"hello","trainee_id":who,"name":who,"exercise":"arc_swipe","seed":1}),
        )
    };
    // The stalled client: its sink holds one message and is never read.
    let (mut stalled_in, s_rx) = mpsc::channel::<Result<Message, Infallible>>(4);
    let (s_tx, _stalled_out) = mpsc::channel::<Message>(0);
    stalled_in.send(hello("stalled")).await.expect("send");
    tokio::spawn(ws::serve(s_tx, s_rx, hub.clone(), Admission::everyone()));
    // The healthy client, on the same worker thread, read as fast as it
    // comes: its queue to the test is deep, so only a test task starved
    // for many seconds could make it fall behind.
    let (mut healthy_in, h_rx) = mpsc::channel::<Result<Message, Infallible>>(4);
    let (h_tx, mut healthy_out) = mpsc::channel::<Message>(1024);
    healthy_in.send(hello("healthy")).await.expect("send");
    tokio::spawn(ws::serve(h_tx, h_rx, hub.clone(), Admission::everyone()));
    // No wall-clock bound: on a loaded machine any tick may be late for
    // reasons of its own. What a stalled client could do to another session
    // is hold up the tick thread they share (`workers: 1`) by waiting on its
    // full queue; the healthy session would then stop stepping. So: the
    // stalled session is ended (its queue filled) while the healthy one
    // runs, and the healthy one goes on stepping, its states coming, for two
    // more simulated seconds after that.
    let overflowed = || hub.stats.overflowed.load(Ordering::Relaxed);
    let mut healthy_time = 0.0;
    let mut stalled_ended_at = None;
    // A guard against a hang, not a measurement: far beyond any run.
    let watched = tokio::time::timeout(Duration::from_secs(120), async {
        while let Some(m) = healthy_out.next().await {
            let Message::Text(t) = m else { continue };
            let v: Value = serde_json::from_str(&t).expect("json");
            assert!(
                v["type"] != "summary" && v["type"] != "error",
                "the healthy session goes on: {v}"
            );
            if v["type"] == "state" {
                healthy_time = v["time"].as_f64().expect("time");
            }
            if stalled_ended_at.is_none() && overflowed() >= 1 {
                stalled_ended_at = Some(healthy_time);
            }
            if stalled_ended_at.is_some_and(|t0| healthy_time > t0 + 2.0) {
                return;
            }
        }
        panic!("the healthy session's stream ended");
    })
    .await;
    assert!(
        watched.is_ok(),
        "the healthy session stopped stepping (at {healthy_time} s; stalled one ended at {stalled_ended_at:?})"
    );
    assert_eq!(overflowed(), 1, "only the stalled session was ended");
    writer.flush().expect("flush");
    let stalled = storage
        .sessions(&excaval::storage::SessionFilter {
            trainee: Some("stalled".into()),
            ..Default::default()
        })
        .expect("query");
    assert_eq!(stalled.len(), 1);
    assert_eq!(
        stalled[0].status, "interrupted",
        "its queue filled and it ended"
    );
}

/// Regression: two `restart`s without a pause closed the connection at the
/// second summary and stored the third attempt as interrupted after one
/// step.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn back_to_back_restarts_keep_the_session_and_lose_no_attempt() {
    let dir = tempfile::tempdir().expect("tmp");
    let (hub, storage, writer) = hub(dir.path());
    let (mut to_server, mut from_server, task) = open_session(hub, "restarter", 5).await;
    let (mut welcomes, mut summaries, mut closed) = (Vec::new(), Vec::new(), None);
    let mut ended = false;
    while let Some(m) = from_server.next().await {
        let v: Value = match m {
            Message::Text(t) => serde_json::from_str(&t).expect("json"),
            Message::Close(frame) => {
                closed = frame.map(|f| f.code);
                break;
            }
            _ => continue,
        };
        match v["type"].as_str() {
            Some("welcome") => {
                welcomes.push(v["session_id"].as_str().expect("id").to_string());
                if welcomes.len() == 1 {
                    // Three restarts in one burst, no gap between them.
                    for _ in 0..3 {
                        to_server
                            .send(text(serde_json::json!({"v":1,"type":"restart"})))
                            .await
                            .expect("send");
                    }
                }
            }
            Some("state") => {
                let last_state_time = v["time"].as_f64().expect("time");
                // The attempt after the burst runs on; end it after 2 s.
                if welcomes.len() >= 2 && last_state_time > 2.0 && !ended {
                    ended = true;
                    to_server
                        .send(text(serde_json::json!({"v":1,"type":"end"})))
                        .await
                        .expect("send");
                }
            }
            Some("summary") => summaries.push(v),
            _ => {}
        }
    }
    drop(to_server);
    let _ = tokio::time::timeout(Duration::from_secs(5), task).await;
    assert_eq!(closed, Some(ws::close::NORMAL), "closed only after the end");
    assert!(welcomes.len() >= 2, "the restart opened a successor");
    assert_eq!(summaries.len(), welcomes.len(), "one summary per attempt");
    let (last, earlier) = summaries.split_last().expect("summaries");
    assert!(earlier.iter().all(|s| s["restarting"] == true));
    assert_eq!(last["restarting"], false);
    assert!(
        last["steps"].as_u64().expect("steps") > 60,
        "the last attempt ran"
    );
    writer.flush().expect("flush");
    for id in &welcomes {
        let row = storage.session(id).expect("query").expect("stored");
        assert_eq!(row.status, "ended", "no attempt is lost as interrupted");
    }
}
