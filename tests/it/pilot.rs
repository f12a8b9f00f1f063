//! Sessions the server drives from a trained policy (`serve --policies`,
//! `GET /api/policies`, `hello.pilot`): a real server, a real WebSocket,
//! real SQLite.
//!
//! The policy is the committed fixture `tests/data/policies/swing-left.json`
//! (the browser test serves it too): untrained, 8 hidden units, its actor's
//! output bias set so that it swings left and raises the boom, 30 actions.
//! `EXCAVAL_BLESS=1 cargo test --test it pilot` rewrites it.

use std::path::{Path, PathBuf};
use std::time::Duration;

use excaval::ppo::excavator::ExcavatorConfig;
use excaval::ppo::{Hyper, Learner, PolicyFile};
use futures_util::{SinkExt, StreamExt};
use serde_json::{json, Value};
use tokio_tungstenite::tungstenite::Message;

use crate::common::{get, serve_config};

type Ws =
    tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

/// The fixture's name (its file stem) and actions per episode.
const NAME: &str = "swing-left";
const MAX_STEPS: usize = 30;

fn fixture_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("tests/data/policies/{NAME}.json"))
}

/// The fixture policy as this build makes it.
fn fixture() -> PolicyFile {
    let hyper = Hyper {
        hidden: vec![8],
        ..Hyper::default()
    };
    let learner = Learner::new(19, 4, hyper, 3);
    let env = ExcavatorConfig {
        max_steps: MAX_STEPS,
        ..Default::default()
    };
    let mut file = PolicyFile::from_learner(&learner, serde_json::to_value(&env).expect("json"));
    // An untrained actor's output is near 0 (gain 0.01), inside the valves'
    // dead band: the bias makes the mean action swing left, boom up.
    file.actor.last_mut().expect("an output layer").b = vec![0.5, 0.3, 0.0, 0.0];
    file
}

#[test]
fn the_committed_fixture_policy_is_the_one_this_test_makes() {
    let made = fixture();
    if std::env::var("EXCAVAL_BLESS").as_deref() == Ok("1") {
        made.save(&fixture_path()).expect("write the fixture");
    }
    let committed = PolicyFile::load(&fixture_path()).expect(
        "tests/data/policies/swing-left.json loads (EXCAVAL_BLESS=1 cargo test --test it pilot writes it)",
    );
    assert_eq!(
        committed, made,
        "regenerate with EXCAVAL_BLESS=1 cargo test --test it pilot"
    );
}

async fn say(ws: &mut Ws, v: Value) {
    ws.send(Message::Text(v.to_string().into()))
        .await
        .expect("send");
}

/// The next text message as JSON, or the close frame's code; `None` when
/// the connection ended without one.
async fn next(ws: &mut Ws) -> Option<Result<Value, u16>> {
    loop {
        let m = tokio::time::timeout(Duration::from_secs(20), ws.next())
            .await
            .ok()??
            .ok()?;
        match m {
            Message::Text(t) => return Some(Ok(serde_json::from_str(&t).expect("JSON"))),
            Message::Close(c) => return Some(Err(c.map_or(0, |c| c.code.into()))),
            _ => {}
        }
    }
}

fn hello(trainee: &str, pilot: &str) -> Value {
    json!({"v":1,"type":"hello","trainee_id":trainee,"name":"Watcher","exercise":"arc_swipe","seed":3,"pilot":pilot})
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_piloted_session_moves_on_its_own_and_ends_when_the_policy_is_done() {
    let dir = tempfile::tempdir().expect("tmp");
    let policies = dir.path().join("policies");
    std::fs::create_dir(&policies).expect("mkdir");
    // As made here, not copied: the committed file is checked on its own.
    fixture()
        .save(&policies.join(format!("{NAME}.json")))
        .expect("save");
    // A broken file is left out, never fatal.
    std::fs::write(policies.join("broken.json"), "{").expect("write");
    let config = excaval::server::ServeConfig {
        policies,
        ..serve_config(dir.path())
    };
    let db = config.db.clone();
    let server = excaval::server::Server::start(config)
        .await
        .expect("the server starts");
    let base = format!("http://{}", server.addr);

    // Listed without a token, as its file records it.
    let (status, body) = get(&format!("{base}/api/policies"), None).await;
    assert_eq!(status, 200, "{body}");
    let listed: Value = serde_json::from_str(&body).expect("json");
    assert_eq!(
        listed,
        json!({"policies": [{"name": NAME, "reward": "task", "observation": "paper",
            "max_steps": MAX_STEPS, "engine_speed": 1800.0, "global_step": 0}]})
    );

    let url = format!("ws://{}/ws", server.addr);
    let (mut ws, _) = tokio_tungstenite::connect_async(url.as_str())
        .await
        .expect("connects");
    // An unknown policy opens nothing; the same connection may try again.
    say(&mut ws, hello("watcher-1", "broken")).await;
    let refused = next(&mut ws).await.expect("an answer").expect("a message");
    assert_eq!(refused["type"], "error", "{refused}");
    assert_eq!(refused["code"], "invalid", "{refused}");
    assert!(refused["message"]
        .as_str()
        .unwrap_or("")
        .contains("/api/policies"));
    say(&mut ws, hello("watcher-1", NAME)).await;
    let welcome = next(&mut ws).await.expect("an answer").expect("a message");
    assert_eq!(welcome["type"], "welcome", "{welcome}");
    assert_eq!(welcome["pilot"], NAME);
    let session_id = welcome["session_id"].as_str().expect("id").to_string();

    // The client's sticks are ignored: full right swing all along, and the
    // machine swings left (the policy's way).
    let mut swings = Vec::new();
    let mut seq = 0;
    let summary = loop {
        match next(&mut ws).await.expect("the session goes on") {
            Ok(m) if m["type"] == "state" => {
                swings.push(m["joints"][0]["angle"].as_f64().expect("angle"));
                seq += 1;
                say(&mut ws, json!({"v":1,"type":"setpoints","seq":seq,"swing":-1.0,"boom":-1.0,"stick":0.0,"bucket":0.0,"engine_speed":1133.0})).await;
            }
            Ok(m) if m["type"] == "summary" => break m,
            Ok(m) if m["type"] == "error" => panic!("{m}"),
            Ok(_) => {}
            Err(code) => panic!("closed ({code}) before the summary"),
        }
    };
    // On its own, once the policy's 30 actions (3 s) are used, after the
    // engine started: as an `end` ends it, and well before time is up.
    assert_eq!(summary["status"], "ended", "{summary}");
    assert_eq!(summary["restarting"], false);
    let steps = summary["steps"].as_u64().expect("steps");
    assert!((180..60 * 12).contains(&steps), "{steps} steps");
    assert_eq!(next(&mut ws).await, Some(Err(1000)), "a normal close");
    let (first, last) = (swings[0], swings[swings.len() - 1]);
    assert!(
        last > first + 0.02,
        "the machine swung left: {first} → {last}"
    );
    // The dial is the policy's: the engine runs at its 1,800 rpm, not 1,133.
    assert!(
        summary["metrics"]["Engine RPM (%)"].as_f64().expect("rpm") > 1_700.0,
        "{}",
        summary["metrics"]
    );

    // Stored as the trainee's live session, with the policy as its origin;
    // the refused hello stored nothing.
    server.flush().await.expect("flush");
    let c = rusqlite::Connection::open(&db).expect("db");
    let rows: Vec<(String, String, String, Option<String>)> = c
        .prepare("SELECT id, trainee_id, source, origin FROM sessions")
        .expect("query")
        .query_map([], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?)))
        .expect("rows")
        .collect::<Result<_, _>>()
        .expect("rows");
    assert_eq!(rows.len(), 1, "{rows:?}");
    let (id, trainee, source, origin) = &rows[0];
    assert_eq!(
        (id.as_str(), trainee.as_str(), source.as_str()),
        (session_id.as_str(), "watcher-1", "live")
    );
    let origin: Value = serde_json::from_str(origin.as_deref().expect("an origin")).expect("json");
    assert_eq!(origin, json!({"pilot": NAME}));
    server.stop().await.expect("stops");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn without_a_policies_folder_nothing_is_offered_and_every_pilot_is_unknown() {
    let dir = tempfile::tempdir().expect("tmp");
    let server = excaval::server::Server::start(serve_config(dir.path()))
        .await
        .expect("the server starts without the folder");
    let (status, body) = get(&format!("http://{}/api/policies", server.addr), None).await;
    assert_eq!((status, body.as_str()), (200, r#"{"policies":[]}"#));
    let url = format!("ws://{}/ws", server.addr);
    let (mut ws, _) = tokio_tungstenite::connect_async(url.as_str())
        .await
        .expect("connects");
    say(&mut ws, hello("watcher-2", NAME)).await;
    let refused = next(&mut ws).await.expect("an answer").expect("a message");
    assert_eq!(
        (refused["type"].as_str(), refused["code"].as_str()),
        (Some("error"), Some("invalid")),
        "{refused}"
    );
    server.stop().await.expect("stops");
}

/// A policy trained under the exercise's `gates` rule can pilot (its goal
/// follows the session's exercise events, `ppo::pilot`), and one whose
/// settings do not validate cannot.
#[test]
fn a_policy_of_the_gates_goal_rule_can_pilot_and_a_bad_one_cannot() {
    use excaval::ppo::excavator::GoalRule;
    use excaval::ppo::pilot::PolicyPilot;
    let mut file = fixture();
    let env = ExcavatorConfig {
        max_steps: MAX_STEPS,
        goal_rule: GoalRule::Gates,
        ..Default::default()
    };
    file.env = serde_json::to_value(&env).expect("json");
    let config = PolicyPilot::check(&file).expect("a gates policy pilots");
    assert_eq!(config.goal_rule, GoalRule::Gates);
    let bad = ExcavatorConfig {
        max_steps: 0,
        ..env
    };
    file.env = serde_json::to_value(&bad).expect("json");
    let err = PolicyPilot::check(&file).expect_err("refused");
    assert!(err.to_string().contains("max_steps"), "{err}");
}
