//! What the server promises an attacker: enrolled identities, origins,
//! capacity, security headers, id rules on every way in, close codes.
//! (Tokens on every REST endpoint, the bearer scheme's spelling and the
//! enrolment body are tests/it/rest.rs's, without a socket.)

use std::time::Duration;

use futures_util::{SinkExt, StreamExt};
use serde_json::{json, Value};
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use tokio_tungstenite::tungstenite::Message;

use crate::common::{get, post, serve_config, TestServer, TOKEN};

type Socket =
    tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

/// A test server with its configuration changed by `change`.
async fn start_with(change: impl FnOnce(&mut excaval::server::ServeConfig)) -> TestServer {
    let dir = tempfile::tempdir().expect("tmp");
    let mut config = serve_config(dir.path());
    change(&mut config);
    let server = excaval::server::Server::start(config)
        .await
        .expect("server starts");
    TestServer { server, dir }
}

async fn connect(url: &str, origin: Option<&str>) -> Result<Socket, u16> {
    let mut req = url.into_client_request().expect("request");
    if let Some(o) = origin {
        req.headers_mut()
            .insert("origin", o.parse().expect("header value"));
    }
    match tokio_tungstenite::connect_async(req).await {
        Ok((ws, _)) => Ok(ws),
        Err(tokio_tungstenite::tungstenite::Error::Http(resp)) => Err(resp.status().as_u16()),
        Err(e) => panic!("connect: {e}"),
    }
}

/// Send a `hello`; the first answer (`welcome` or `error`) and, after an
/// error, the close code.
async fn hello(
    ws: &mut Socket,
    trainee: &str,
    name: &str,
    credential: Option<&str>,
) -> (Value, Option<u16>) {
    let mut msg = json!({"v":1,"type":"hello","trainee_id":trainee,"name":name,"exercise":"arc_swipe","seed":3});
    if let Some(c) = credential {
        msg["credential"] = json!(c);
    }
    ws.send(Message::Text(msg.to_string().into()))
        .await
        .expect("send");
    let first = loop {
        match tokio::time::timeout(Duration::from_secs(20), ws.next()).await {
            Ok(Some(Ok(Message::Text(t)))) => {
                break serde_json::from_str::<Value>(&t).expect("json")
            }
            Ok(Some(Ok(_))) => continue,
            other => panic!("no answer to hello: {other:?}"),
        }
    };
    if first["type"] != "error" {
        return (first, None);
    }
    let code = loop {
        match tokio::time::timeout(Duration::from_secs(20), ws.next()).await {
            Ok(Some(Ok(Message::Close(f)))) => break f.map(|f| u16::from(f.code)),
            Ok(Some(Ok(_))) => continue,
            _ => break None,
        }
    };
    (first, code)
}

async fn enrol(t: &TestServer, id: &str, name: &str) -> (u16, Value) {
    let (status, body) = post(
        &t.url("/api/trainees"),
        Some(TOKEN),
        json!({"id": id, "name": name}).to_string(),
    )
    .await;
    (status, serde_json::from_str(&body).unwrap_or(Value::Null))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn only_enrolled_trainees_with_their_credential_open_sessions() {
    let t = start_with(|c| c.open_enrolment = false).await;
    let mut ws = connect(&t.ws(), None).await.expect("connects");
    let (answer, close) = hello(&mut ws, "ann", "Ann", None).await;
    assert_eq!(answer["code"], "unauthorized", "{answer}");
    assert_eq!(close, Some(excaval::api::ws::close::POLICY));

    // Enrolment (its refusals are tests/it/rest.rs's, without a socket).
    let (status, e) = enrol(&t, "ann", "Ann").await;
    assert_eq!(status, 201, "{e}");
    let credential = e["credential"].as_str().expect("a credential").to_string();

    let mut ws = connect(&t.ws(), None).await.expect("connects");
    let (answer, _) = hello(&mut ws, "ann", "Ann", Some("WRONG-CODE0")).await;
    assert_eq!(answer["code"], "unauthorized");
    let mut ws = connect(&t.ws(), None).await.expect("connects");
    let (answer, _) = hello(
        &mut ws,
        "ann",
        "Someone else",
        Some(&credential.to_lowercase()),
    )
    .await;
    assert_eq!(answer["type"], "welcome", "{answer}");
    // The welcome names the learned scorer's models (issue #14 §2).
    assert!(
        answer["scorer"]["dynamic_features"]
            .as_array()
            .is_some_and(|f| !f.is_empty())
            && answer["scorer"]["trained_on"]
                .as_str()
                .is_some_and(|t| t.starts_with("sha256:")),
        "{answer}"
    );
    drop(ws);

    // A new credential revokes the old one.
    let (status, body) = post(
        &t.url("/api/trainees/ann/credential"),
        Some(TOKEN),
        String::new(),
    )
    .await;
    assert_eq!(status, 200, "{body}");
    let fresh: Value = serde_json::from_str(&body).expect("json");
    let mut ws = connect(&t.ws(), None).await.expect("connects");
    let (answer, _) = hello(&mut ws, "ann", "Ann", Some(&credential)).await;
    assert_eq!(
        answer["code"], "unauthorized",
        "the old credential is revoked"
    );
    let mut ws = connect(&t.ws(), None).await.expect("connects");
    let (answer, _) = hello(&mut ws, "ann", "Ann", fresh["credential"].as_str()).await;
    assert_eq!(answer["type"], "welcome");

    // The hello's name never renamed the trainee.
    let (_, list) = get(&t.url("/api/trainees"), Some(TOKEN)).await;
    let list: Value = serde_json::from_str(&list).expect("json");
    assert_eq!(list[0]["name"], "Ann");
    assert_eq!(list[0]["enrolled"], true);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn open_enrolment_admits_new_ids_but_never_an_enrolled_one_without_its_credential() {
    let t = start_with(|c| c.open_enrolment = true).await;
    let (_, e) = enrol(&t, "bea", "Bea").await;
    let mut ws = connect(&t.ws(), None).await.expect("connects");
    let (answer, _) = hello(&mut ws, "bea", "Impostor", None).await;
    assert_eq!(answer["code"], "unauthorized");
    let mut ws = connect(&t.ws(), None).await.expect("connects");
    let (answer, _) = hello(&mut ws, "bea", "Bea", e["credential"].as_str()).await;
    assert_eq!(answer["type"], "welcome");
    let mut ws2 = connect(&t.ws(), None).await.expect("connects");
    let (answer, _) = hello(&mut ws2, "walk-in", "Walk In", None).await;
    assert_eq!(answer["type"], "welcome", "a new id is admitted");
    drop((ws, ws2));
    // A second hello under the same id with another name renames nothing.
    let mut ws = connect(&t.ws(), None).await.expect("connects");
    let (answer, _) = hello(&mut ws, "walk-in", "Renamed", None).await;
    assert_eq!(answer["type"], "welcome");
    t.server_flush().await;
    let (_, list) = get(&t.url("/api/trainees"), Some(TOKEN)).await;
    let list: Value = serde_json::from_str(&list).expect("json");
    let walk_in = list
        .as_array()
        .expect("list")
        .iter()
        .find(|r| r["id"] == "walk-in")
        .expect("stored");
    assert_eq!(walk_in["name"], "Walk In");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn websockets_from_foreign_origins_are_refused() {
    let t = start_with(|c| c.allowed_origins = vec!["https://hud.example.org".into()]).await;
    assert_eq!(
        connect(&t.ws(), Some("http://evil.example")).await.err(),
        Some(403)
    );
    let own = format!("http://{}", t.server.addr);
    assert!(
        connect(&t.ws(), Some(&own)).await.is_ok(),
        "the server's own pages"
    );
    assert!(
        connect(&t.ws(), Some("https://hud.example.org"))
            .await
            .is_ok(),
        "allow-listed"
    );
    assert!(
        connect(&t.ws(), None).await.is_ok(),
        "non-browser clients send no Origin"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_hello_past_the_session_cap_gets_a_capacity_error() {
    let t = start_with(|c| c.live.max_sessions = 1).await;
    let mut first = connect(&t.ws(), None).await.expect("connects");
    let (answer, _) = hello(&mut first, "one", "One", None).await;
    assert_eq!(answer["type"], "welcome");
    let mut second = connect(&t.ws(), None).await.expect("connects");
    let (answer, close) = hello(&mut second, "two", "Two", None).await;
    assert_eq!(answer["code"], "capacity", "{answer}");
    assert_eq!(close, Some(excaval::api::ws::close::TRY_AGAIN_LATER));
    let (_, metrics) = get(&t.url("/metrics"), None).await;
    assert!(metrics.contains("excaval_session_capacity 1"), "{metrics}");
    assert!(metrics.contains("excaval_open_sessions 1"));
    assert!(metrics.contains("excaval_refused_sessions_total 1"));
    // The place comes back when the first session's connection goes.
    drop(first);
    let mut third = None;
    for _ in 0..100 {
        let mut ws = connect(&t.ws(), None).await.expect("connects");
        let (answer, _) = hello(&mut ws, "three", "Three", None).await;
        if answer["type"] == "welcome" {
            third = Some(ws);
            break;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    assert!(third.is_some(), "a place was freed");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn pages_carry_security_headers_and_vendor_serves_only_what_pages_load() {
    let t = start_with(|_| {}).await;
    let resp = reqwest::get(t.url("/")).await.expect("get");
    assert_eq!(resp.status(), 200);
    let h = resp.headers();
    let csp = h["content-security-policy"].to_str().expect("ascii");
    assert!(csp.contains("script-src 'self' 'sha256-"), "{csp}");
    assert!(!csp.contains("unsafe-inline"));
    assert!(csp.contains("frame-ancestors 'none'"));
    assert_eq!(h["x-content-type-options"], "nosniff");
    assert_eq!(h["x-frame-options"], "DENY");
    let (status, _) = get(&t.url("/vendor/three/build/three.module.js"), None).await;
    assert_eq!(status, 200);
    for hidden in [
        "/vendor/playwright-core/package.json",
        "/vendor/three/package.json",
        "/vendor/../Cargo.toml",
        "/vendor/three/build/../../playwright-core/index.js",
    ] {
        let (status, _) = get(&t.url(hidden), None).await;
        assert_eq!(status, 404, "{hidden}");
    }
    let api = reqwest::get(t.url("/api/sessions")).await.expect("get");
    assert_eq!(api.headers()["x-content-type-options"], "nosniff");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_oversize_frame_closes_with_1009_and_an_invalid_one_with_1002() {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let t = start_with(|_| {}).await;
    // Over the codec's limit (4 × 64 KiB).
    let mut ws = connect(&t.ws(), None).await.expect("connects");
    let big = "x".repeat(300 * 1024);
    let _ = ws.send(Message::Text(big.into())).await;
    let mut code = None;
    while let Ok(Some(m)) = tokio::time::timeout(Duration::from_secs(10), ws.next()).await {
        if let Ok(Message::Close(f)) = m {
            code = f.map(|f| u16::from(f.code));
            break;
        }
    }
    assert_eq!(code, Some(excaval::api::ws::close::TOO_BIG));

    // A frame with a reserved bit set (no extension negotiated), raw.
    let mut tcp = tokio::net::TcpStream::connect(t.server.addr)
        .await
        .expect("tcp");
    let upgrade = format!(
        "GET /ws HTTP/1.1\r\nHost: {}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\
         Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n",
        t.server.addr
    );
    tcp.write_all(upgrade.as_bytes()).await.expect("write");
    let mut head = vec![0u8; 1024];
    let n = tcp.read(&mut head).await.expect("read");
    assert!(String::from_utf8_lossy(&head[..n]).starts_with("HTTP/1.1 101"));
    // FIN + RSV1 + text, masked, empty payload.
    tcp.write_all(&[0xC1, 0x80, 1, 2, 3, 4])
        .await
        .expect("write");
    let mut frame = vec![0u8; 64];
    let n = tokio::time::timeout(Duration::from_secs(10), tcp.read(&mut frame))
        .await
        .expect("an answer")
        .expect("read");
    assert!(n >= 4, "a close frame, got {n} bytes");
    assert_eq!(frame[0], 0x88, "a close frame");
    assert_eq!(
        u16::from_be_bytes([frame[2], frame[3]]),
        excaval::api::ws::close::PROTOCOL
    );
}
