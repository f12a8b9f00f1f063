//! The WebSocket logic over in-memory channels: no network, same code.

use std::convert::Infallible;
use std::time::Duration;

use axum::extract::ws::Message;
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

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn serve_runs_a_session_over_channels() {
    let dir = tempfile::tempdir().expect("tmp");
    let (hub, storage, writer) = hub(dir.path());
    let (mut to_server, server_in) = mpsc::channel::<Result<Message, Infallible>>(64);
    let (server_out, mut from_server) = mpsc::channel::<Message>(64);
    let task = tokio::spawn(ws::serve(server_out, server_in, hub));
    to_server
        .send(text(serde_json::json!({"v":1,"type":"hello","trainee_id":"chan","name":"Chan","exercise":"arc_swipe","seed":2})))
        .await
        .expect("send");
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
    let task = tokio::spawn(ws::serve(server_out, server_in, hub));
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
