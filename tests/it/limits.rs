//! Connection limits under attack, bounded: a slowloris and idle
//! connections past the open-file limit leave `/healthz` answering.

use std::process::Command;
use std::time::Duration;

use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

use crate::common::{serve_config, spawn_serve, SpawnedServer, TestServer};

/// `GET /healthz` on a fresh connection, with a hang guard (not a timing
/// assertion: a server that never answers fails here instead of hanging).
async fn healthz(addr: &str) -> bool {
    let client = reqwest::Client::builder()
        .timeout(Duration::from_secs(20))
        .build()
        .expect("client");
    match client.get(format!("http://{addr}/healthz")).send().await {
        Ok(r) => r.status() == 200,
        Err(_) => false,
    }
}

/// Whether the server closes `tcp` (EOF or reset) within the hang guard.
async fn closed_by_server(tcp: &mut TcpStream) -> bool {
    let mut buf = [0u8; 512];
    loop {
        match tokio::time::timeout(Duration::from_secs(20), tcp.read(&mut buf)).await {
            Err(_) => return false,
            Ok(Ok(0)) | Ok(Err(_)) => return true,
            Ok(Ok(_)) => continue,
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_slowloris_is_cut_off_and_healthz_keeps_answering() {
    let dir = tempfile::tempdir().expect("tmp");
    let mut config = serve_config(dir.path());
    config.limits.header_timeout = Duration::from_millis(500);
    config.limits.idle_timeout = Duration::from_secs(1);
    let t = TestServer {
        server: excaval::server::Server::start(config)
            .await
            .expect("starts"),
        dir,
    };
    let addr = t.server.addr.to_string();
    // Half-sent requests, and connections that never send anything.
    let mut loris = Vec::new();
    for k in 0..40 {
        let mut tcp = TcpStream::connect(&addr).await.expect("connect");
        if k % 2 == 0 {
            tcp.write_all(b"GET /healthz HTTP/1.1\r\nHost: x\r\nX-Slow: ")
                .await
                .expect("write");
        }
        loris.push(tcp);
    }
    // One that trickles a byte every 100 ms, to 4 s if allowed.
    let trickle_addr = addr.clone();
    let trickle = tokio::spawn(async move {
        let mut tcp = TcpStream::connect(trickle_addr).await.expect("connect");
        let head = b"GET /healthz HTTP/1.1\r\nHost: x\r\nX-Pad: aaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaa\r\n\r\n";
        for b in head {
            if tcp.write_all(&[*b]).await.is_err() {
                return true;
            }
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
        false
    });
    assert!(healthz(&addr).await, "healthz answers during the attack");
    for tcp in &mut loris {
        assert!(closed_by_server(tcp).await, "a slow connection was closed");
    }
    assert!(
        trickle.await.expect("trickle task"),
        "the trickling client was cut off before its headers ended"
    );
    assert!(healthz(&addr).await, "healthz answers after the attack");
    let (_, metrics) = crate::common::get(&format!("http://{addr}/metrics"), None).await;
    assert!(metrics.contains("excaval_connection_capacity"), "{metrics}");
    t.server.stop().await.expect("stops");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn idle_connections_past_the_fd_limit_leave_healthz_answering() {
    // This test process holds a few hundred sockets of its own.
    excaval::api::connections::raise_fd_limit();
    let dir = tempfile::tempdir().expect("tmp");
    let db = dir.path().join("x.db");
    // The server under a hard limit of 200 descriptors.
    let mut command = Command::new("sh");
    command
        .arg("-c")
        .arg("ulimit -n 200 && exec \"$0\" \"$@\"")
        .arg(env!("CARGO_BIN_EXE_excaval"))
        .args([
            "serve",
            "--addr",
            "127.0.0.1:0",
            "--rubric-only",
            "--instructor-token",
            "t",
        ])
        .arg("--db")
        .arg(&db);
    let SpawnedServer {
        mut child,
        addr,
        startup,
        rest: log,
    } = spawn_serve(command);
    let cap = startup
        .iter()
        .find_map(|l| l.split("max_connections=").nth(1))
        .and_then(|rest| rest.split_whitespace().next())
        .unwrap_or("");
    assert_eq!(cap, "100", "the cap fits under the lowered limit");
    // Twice the limit in idle connections, more than the server could hold.
    let mut idle = Vec::new();
    for _ in 0..400 {
        if let Ok(tcp) = TcpStream::connect(&addr).await {
            idle.push(tcp);
        }
    }
    for _ in 0..5 {
        assert!(
            healthz(&addr).await,
            "healthz answers with 400 idle connections"
        );
    }
    let (_, metrics) = crate::common::get(&format!("http://{addr}/metrics"), None).await;
    let evicted: u64 = metrics
        .lines()
        .find_map(|l| l.strip_prefix("excaval_evicted_connections_total "))
        .and_then(|v| v.parse().ok())
        .expect("the eviction counter");
    assert!(evicted >= 300, "idle connections gave way: {evicted}");
    drop(idle);
    let _ = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status();
    let exit = child.wait().expect("exits");
    let log = log.join().expect("log").join("\n");
    assert!(exit.success(), "exit status {exit:?}: {log}");
    assert!(!log.contains("Too many open files"), "{log}");
}
