//! The server as a process: SIGKILL loses at most a second, SIGTERM ends
//! sessions cleanly and exits 0.

use std::process::{Child, Command};
use std::time::{Duration, Instant};

use excaval::storage::Storage;
use futures_util::{SinkExt, StreamExt};
use serde_json::Value;
use tokio_tungstenite::tungstenite::Message;

use crate::common::spawn_serve;

/// Start `excaval serve` on an ephemeral port; returns the child and its address.
fn spawn_server(dir: &std::path::Path) -> (Child, String) {
    spawn_server_with(dir, &[])
}

/// [`spawn_server`] with extra `serve` arguments.
fn spawn_server_with(dir: &std::path::Path, extra: &[&str]) -> (Child, String) {
    let mut command = Command::new(env!("CARGO_BIN_EXE_excaval"));
    command
        .args(["serve", "--addr", "127.0.0.1:0", "--instructor-token", "t"])
        // Durability, not identity: any trainee id opens a session.
        .arg("--open-enrolment")
        .args(extra)
        .arg("--db")
        .arg(dir.join("excaval.db"));
    let server = spawn_serve(command);
    (server.child, server.addr)
}

/// Drive a session with a constant swing for `seconds`; returns the session
/// id and the simulated time of the last state frame seen.
async fn drive_for(
    ws: &mut tokio_tungstenite::WebSocketStream<
        tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>,
    >,
    seconds: f64,
) -> (String, f64) {
    let hello = r#"{"v":1,"type":"hello","trainee_id":"proc","name":"Proc","exercise":"arc_swipe","seed":1}"#;
    ws.send(Message::Text(hello.into())).await.expect("send");
    let (mut id, mut last_time, mut seq) = (String::new(), 0.0, 0u64);
    let end = Instant::now() + Duration::from_secs_f64(seconds);
    while Instant::now() < end {
        let Some(Ok(Message::Text(t))) = ws.next().await else {
            break;
        };
        let v: Value = serde_json::from_str(&t).expect("json");
        match v["type"].as_str() {
            Some("welcome") => id = v["session_id"].as_str().expect("id").to_string(),
            Some("state") => {
                last_time = v["time"].as_f64().expect("time");
                seq += 1;
                let sp = format!(
                    r#"{{"v":1,"type":"setpoints","seq":{seq},"swing":0.4,"boom":0,"stick":0,"bucket":0}}"#
                );
                ws.send(Message::Text(sp.into())).await.expect("send");
            }
            _ => {}
        }
    }
    (id, last_time)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sigkill_loses_at_most_the_last_second_of_a_session() {
    let dir = tempfile::tempdir().expect("tmp");
    let (mut child, addr) = spawn_server(dir.path());
    let (mut ws, _) = tokio_tungstenite::connect_async(format!("ws://{addr}/ws"))
        .await
        .expect("connects");
    let (id, last_time) = drive_for(&mut ws, 3.0).await;
    child.kill().expect("SIGKILL");
    let _ = child.wait();
    assert!(last_time > 2.0, "the session ran ({last_time} s)");
    let storage = Storage::open(&dir.path().join("excaval.db")).expect("database survives");
    let samples = storage.samples(&id).expect("samples");
    let stored = samples.last().map_or(0.0, |s| s.1);
    assert!(
        stored >= last_time - 1.0,
        "stored up to {stored} s, client saw {last_time} s"
    );
    let row = storage.session(&id).expect("row").expect("session");
    assert_eq!(row.status, "live");
    // The next start completes the interrupted record from what was stored.
    let (mut again, _) = spawn_server(dir.path());
    again.kill().expect("SIGKILL");
    let _ = again.wait();
    let row = storage.session(&id).expect("row").expect("session");
    let last = samples.last().expect("a sample");
    assert_eq!(row.status, "interrupted");
    assert_eq!(row.steps, Some(last.0), "steps of the last stored sample");
    assert_eq!(
        row.expert,
        Some(false),
        "an interrupted session is not expert"
    );
    assert_eq!(
        row.ended_ms,
        Some(row.started_ms + (1000.0 * last.1).round() as i64),
        "ended at its last stored instant"
    );
    let summary = storage.session_summary(&id).expect("q").expect("a summary");
    assert_eq!(summary.status, excaval::storage::SessionStatus::Interrupted);
    let last_metrics: std::collections::BTreeMap<String, f64> =
        serde_json::from_value(last.2.clone()).expect("numbers");
    assert_eq!(summary.metrics, last_metrics, "the last stored metrics");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sigterm_flushes_marks_sessions_interrupted_and_exits_0() {
    let dir = tempfile::tempdir().expect("tmp");
    let (mut child, addr) = spawn_server(dir.path());
    let (mut ws, _) = tokio_tungstenite::connect_async(format!("ws://{addr}/ws"))
        .await
        .expect("connects");
    let (id, _) = drive_for(&mut ws, 1.5).await;
    let status = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .expect("kill");
    assert!(status.success());
    // The client gets its summary, then a close.
    let mut summary = None;
    while let Ok(Some(Ok(m))) = tokio::time::timeout(Duration::from_secs(10), ws.next()).await {
        if let Message::Text(t) = m {
            let v: Value = serde_json::from_str(&t).expect("json");
            if v["type"] == "summary" {
                summary = Some(v);
            }
        }
    }
    assert_eq!(summary.expect("a summary")["status"], "interrupted");
    let exit = child.wait().expect("exits");
    assert!(exit.success(), "exit status {exit:?}");
    let storage = Storage::open(&dir.path().join("excaval.db")).expect("db");
    let row = storage.session(&id).expect("row").expect("session");
    assert_eq!(row.status, "interrupted");
    assert!(storage.session_summary(&id).expect("summary").is_some());
    assert!(!storage.samples(&id).expect("samples").is_empty());
}

/// Regression: CI once saw a server killed by a SIGTERM sent 50 ms after
/// its address line — the handler was registered in a task not yet polled.
#[test]
fn a_sigterm_right_after_the_address_line_is_a_clean_shutdown() {
    let dir = tempfile::tempdir().expect("tmp");
    let mut command = Command::new(env!("CARGO_BIN_EXE_excaval"));
    command
        .args(["serve", "--addr", "127.0.0.1:0", "--rubric-only"])
        .args(["--instructor-token", "t", "--db"])
        .arg(dir.path().join("excaval.db"));
    let server = spawn_serve(command);
    let mut child = server.child;
    let status = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .expect("kill");
    assert!(status.success());
    let exit = child.wait().expect("exits");
    let log = server.rest.join().expect("log").join("\n");
    assert!(exit.success(), "exit status {exit:?}: {log}");
    assert!(log.contains("everything flushed"), "{log}");
}

/// Each thread of process `pid`: (name, niceness, CPUs it may run on), from /proc.
#[cfg(target_os = "linux")]
fn thread_niceness(pid: u32) -> Vec<(String, i32, String)> {
    let mut out = Vec::new();
    for task in std::fs::read_dir(format!("/proc/{pid}/task")).expect("tasks") {
        let path = task.expect("task").path();
        let (Ok(comm), Ok(stat), Ok(status)) = (
            std::fs::read_to_string(path.join("comm")),
            std::fs::read_to_string(path.join("stat")),
            std::fs::read_to_string(path.join("status")),
        ) else {
            continue; // the thread ended meanwhile
        };
        // Fields after the parenthesised name; niceness is field 19 of stat.
        let after = stat.rsplit_once(')').expect("stat").1;
        let nice: i32 = after
            .split_whitespace()
            .nth(16)
            .expect("nice")
            .parse()
            .expect("int");
        let cpus = status
            .lines()
            .find_map(|l| l.strip_prefix("Cpus_allowed_list:"))
            .expect("Cpus_allowed_list")
            .trim()
            .to_string();
        out.push((comm.trim().to_string(), nice, cpus));
    }
    out
}

#[cfg(target_os = "linux")]
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn serve_runs_its_tick_threads_ahead_of_its_io_threads_each_on_a_cpu_of_its_own() {
    // Niceness above the test's own needs no privilege, so this holds
    // with or without CAP_SYS_NICE: ticks at +2, I/O at +9.
    let base = std::fs::read_to_string("/proc/self/stat").expect("stat");
    let base: i32 = base
        .rsplit_once(')')
        .expect("stat")
        .1
        .split_whitespace()
        .nth(16)
        .expect("nice")
        .parse()
        .expect("int");
    let (tick, io) = ((base + 2).min(19), (base + 9).min(19));
    let dir = tempfile::tempdir().expect("tmp");
    let (mut child, addr) = spawn_server_with(
        dir.path(),
        &[
            "--tick-nice",
            &tick.to_string(),
            "--io-nice",
            &io.to_string(),
        ],
    );
    // A session makes sure the builder and the writer have work behind them.
    let (mut ws, _) = tokio_tungstenite::connect_async(format!("ws://{addr}/ws"))
        .await
        .expect("connects");
    let (id, _) = drive_for(&mut ws, 0.5).await;
    assert!(!id.is_empty(), "a welcome arrived");
    let threads = thread_niceness(child.id());
    child.kill().expect("kill");
    let _ = child.wait();
    let of = |prefix: &str| -> Vec<i32> {
        threads
            .iter()
            .filter(|(n, ..)| n.starts_with(prefix))
            .map(|(_, v, _)| *v)
            .collect()
    };
    let ticks = of("excaval-tick");
    assert!(!ticks.is_empty(), "tick threads in {threads:?}");
    assert!(
        ticks.iter().all(|n| *n == tick),
        "tick threads {ticks:?}, want {tick}"
    );
    for io_thread in ["tokio-rt-worker", "excaval-db-writ", "excaval-builder"] {
        let got = of(io_thread);
        assert!(!got.is_empty(), "{io_thread} in {threads:?}");
        assert!(
            got.iter().all(|n| *n == io),
            "{io_thread} {got:?}, want {io}"
        );
    }
    // One tick thread per CPU by default, each pinned to a different one.
    let mut pinned: Vec<&str> = threads
        .iter()
        .filter(|(n, ..)| n.starts_with("excaval-tick"))
        .map(|(_, _, cpus)| cpus.as_str())
        .collect();
    assert!(
        pinned.iter().all(|c| c.parse::<usize>().is_ok()),
        "each tick thread on one CPU: {pinned:?}"
    );
    pinned.sort_unstable();
    pinned.dedup();
    assert_eq!(pinned.len(), ticks.len(), "distinct CPUs: {threads:?}");
}
