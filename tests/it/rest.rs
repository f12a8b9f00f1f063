//! The REST API without a socket: `excaval::api::app` called through
//! `tower::ServiceExt::oneshot` on a fresh database. Access on every
//! documented endpoint, the scheme's spelling, 404s, bad queries,
//! enrolment, reports, scoring, and the OpenAPI document itself.

use std::collections::BTreeSet;

use excaval::sim::Metrics;
use excaval::storage::WriteOp;
use serde_json::{json, Value};

use crate::common::{TestApp, TOKEN};

const WIDE: &str = include_str!("../data/vortex/wide.csv");

/// Two live sessions: alice's `sa` (token `tok-a`) and bob's `sb` (token
/// `tok-b`), one sample each.
async fn two_sessions(app: &TestApp) {
    let mut ops = Vec::new();
    for (trainee, id, token, started_ms) in [
        ("alice", "sa", "tok-a", 1_000),
        ("bob", "sb", "tok-b", 2_000),
    ] {
        ops.push(WriteOp::Trainee {
            id: trainee.into(),
            name: format!("Trainee {trainee}"),
            now_ms: started_ms,
        });
        ops.push(WriteOp::SessionStarted {
            id: id.into(),
            trainee_id: trainee.into(),
            exercise: "arc_swipe".into(),
            seed: 1,
            started_ms,
            source: "live".into(),
            token: Some(token.into()),
            origin: None,
        });
        ops.push(WriteOp::Sample {
            session_id: id.into(),
            step: 6,
            time: 0.1,
            metrics_json: serde_json::to_string(&Metrics::default()).expect("json"),
        });
    }
    app.write(ops).await;
}

/// Every operation of the served document: `(method, path)`, and whether
/// it asks for the bearer token.
async fn documented(app: &TestApp) -> Vec<(String, String, bool)> {
    let doc = app.get_json("/api/openapi.json").await;
    let mut ops = Vec::new();
    for (path, item) in doc["paths"].as_object().expect("paths") {
        for (method, op) in item.as_object().expect("path item") {
            let secured = op["security"] == json!([{ "bearer": [] }]);
            ops.push((method.to_uppercase(), path.clone(), secured));
        }
    }
    ops
}

/// `path` with its `{id}` filled in: session `sa` or trainee `alice`.
fn concrete(path: &str) -> String {
    let id = if path.starts_with("/api/sessions/") {
        "sa"
    } else {
        "alice"
    };
    path.replace("{id}", id)
}

fn error_of(body: &str) -> Value {
    serde_json::from_str(body).unwrap_or(Value::Null)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_documented_endpoint_checks_its_token() {
    let app = TestApp::new();
    two_sessions(&app).await;
    let ops = documented(&app).await;
    let secured: BTreeSet<_> = ops
        .iter()
        .filter(|o| o.2)
        .map(|o| (o.0.as_str(), o.1.as_str()))
        .collect();
    assert_eq!(
        secured,
        BTreeSet::from([
            ("GET", "/api/trainees"),
            ("POST", "/api/trainees"),
            ("POST", "/api/trainees/{id}/credential"),
            ("GET", "/api/trainees/{id}/progress"),
            ("GET", "/api/sessions"),
            ("GET", "/api/sessions/{id}"),
            ("GET", "/api/sessions/{id}/csv"),
            ("POST", "/api/score"),
        ]),
        "every /api/ operation but the document itself asks for the token"
    );
    for (method, path, needs_token) in &ops {
        let url = concrete(path);
        let what = format!("{method} {url}");
        if !needs_token {
            let (status, _) = app.send(method, &url, None, String::new()).await;
            assert!(![401, 403, 404, 405].contains(&status), "{what}: {status}");
            continue;
        }
        let req = axum::http::Request::builder()
            .method(method.as_str())
            .uri(&url)
            .body(axum::body::Body::empty())
            .expect("request");
        let (status, headers, body) = app.call(req).await;
        assert_eq!(status, 401, "{what}");
        assert_eq!(headers["www-authenticate"], "Bearer", "{what}");
        assert_eq!(
            error_of(&body),
            json!({"error": "unauthorized", "message": "missing or invalid bearer token"}),
            "{what}"
        );
        let (status, body) = app.send(method, &url, Some("wrong"), String::new()).await;
        assert_eq!(status, 403, "{what}");
        assert_eq!(
            error_of(&body),
            json!({"error": "forbidden", "message": "this token does not grant access to this resource"}),
            "{what}"
        );
        // A session's token reads that session and nothing else.
        let own = path.starts_with("/api/sessions/{id}");
        let (status, _) = app.send(method, &url, Some("tok-a"), String::new()).await;
        assert_eq!(
            status,
            if own { 200 } else { 403 },
            "{what} with a session token"
        );
        let (status, body) = app.send(method, &url, Some(TOKEN), String::new()).await;
        assert!(
            ![401, 403, 404, 405].contains(&status),
            "{what} as the instructor: {status} {body}"
        );
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn session_tokens_reach_only_their_session_and_unknown_ones_are_404() {
    let app = TestApp::new();
    two_sessions(&app).await;
    for path in ["/api/sessions/sa", "/api/sessions/sa/csv"] {
        assert_eq!(app.get(path, Some("tok-a")).await.0, 200, "{path}");
        assert_eq!(
            app.get(path, Some("tok-b")).await.0,
            403,
            "{path}: another session's token"
        );
    }
    for path in ["/api/sessions/nope", "/api/sessions/nope/csv"] {
        let (status, body) = app.get(path, Some(TOKEN)).await;
        assert_eq!(status, 404, "{path}");
        assert_eq!(
            error_of(&body),
            json!({"error": "not_found", "message": "not found"})
        );
        assert_eq!(
            app.get(path, Some("tok-a")).await.0,
            403,
            "{path}: no token opens an unknown session"
        );
    }
    let (status, body) = app.get("/api/trainees/nobody/progress", Some(TOKEN)).await;
    assert_eq!(
        (status, error_of(&body)["error"].clone()),
        (404, json!("not_found"))
    );
    let (status, _) = app
        .post(
            "/api/trainees/nobody/credential",
            Some(TOKEN),
            String::new(),
        )
        .await;
    assert_eq!(status, 404);
    // Not an API route: the static folder answers.
    assert_eq!(app.get("/api/nothing-here", Some(TOKEN)).await.0, 404);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_bearer_scheme_is_case_insensitive() {
    let app = TestApp::new();
    let with = |value: String| {
        axum::http::Request::builder()
            .uri("/api/trainees")
            .header("authorization", value)
            .body(axum::body::Body::empty())
            .expect("request")
    };
    for scheme in ["Bearer", "bearer", "BEARER", "bEaReR"] {
        let (status, _, _) = app.call(with(format!("{scheme} {TOKEN}"))).await;
        assert_eq!(status, 200, "{scheme}");
    }
    for bad in [
        format!("Basic {TOKEN}"),
        format!("Bearer{TOKEN}"),
        "Bearer ".to_string(),
    ] {
        let (status, _, _) = app.call(with(bad.clone())).await;
        assert_eq!(status, 401, "{bad}");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn lists_filter_and_a_bad_query_is_400() {
    let app = TestApp::new();
    two_sessions(&app).await;
    let trainees = app.get_json("/api/trainees").await;
    assert_eq!(
        trainees,
        json!([
            {"id": "alice", "name": "Trainee alice", "sessions": 1, "enrolled": false},
            {"id": "bob", "name": "Trainee bob", "sessions": 1, "enrolled": false},
        ])
    );
    let all = app.get_json("/api/sessions").await;
    let ids: Vec<_> = all
        .as_array()
        .expect("list")
        .iter()
        .map(|s| s["id"].clone())
        .collect();
    assert_eq!(ids, [json!("sb"), json!("sa")], "newest first");
    assert_eq!(
        all[0],
        json!({"id": "sb", "trainee_id": "bob", "exercise": "arc_swipe", "seed": 1,
               "started_ms": 2000, "ended_ms": null, "status": "live", "score": null,
               "expert": null, "source": "live", "steps": null})
    );
    let bob = app
        .get_json("/api/sessions?trainee=bob&status=live&limit=5")
        .await;
    assert_eq!(bob.as_array().map(Vec::len), Some(1));
    let later = app.get_json("/api/sessions?from_ms=1500").await;
    assert_eq!(later.as_array().map(Vec::len), Some(1));
    for bad in ["limit=many", "expert=maybe", "from_ms=yesterday"] {
        let (status, _) = app.get(&format!("/api/sessions?{bad}"), Some(TOKEN)).await;
        assert_eq!(status, 400, "{bad}");
    }
    let progress = app.get_json("/api/trainees/alice/progress").await;
    assert_eq!(
        progress,
        json!({"trainee": "alice", "sessions": [{
            "session": "sa", "started_ms": 1000, "status": "live", "score": null, "expert": null,
            "time": null, "goals": null, "infractions": 0.0,
            "engine": {"Engine Average Power": null, "Engine Torque Average": null,
                       "Fuel Consumption Rate Average": null},
        }]})
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn enrolment_checks_its_body_and_enrols_once() {
    let app = TestApp::new();
    let enrol = |id: &str, name: &str| json!({"id": id, "name": name}).to_string();
    let cases = [
        (enrol("<img src=x onerror=alert(1)>", "x"), "the id rule"),
        ("{\"id\":1}".to_string(), "not {id, name}"),
        (
            "{\"id\":\"ann\",\"name\":\"Ann\",\"admin\":true}".to_string(),
            "an unknown field",
        ),
        (enrol("ann", "  "), "an empty name"),
        (enrol("ann", &"n".repeat(129)), "a long name"),
    ];
    for (body, why) in cases {
        let (status, answer) = app.post("/api/trainees", Some(TOKEN), body).await;
        assert_eq!(status, 400, "{why}: {answer}");
        assert_eq!(error_of(&answer)["error"], "bad_request", "{why}");
    }
    let (status, body) = app
        .post("/api/trainees", Some(TOKEN), enrol("ann", " Ann "))
        .await;
    assert_eq!(status, 201, "{body}");
    let first = error_of(&body);
    assert_eq!(
        (first["id"].clone(), first["name"].clone()),
        (json!("ann"), json!("Ann"))
    );
    let credential = first["credential"]
        .as_str()
        .expect("a credential")
        .to_string();
    let (status, body) = app
        .post("/api/trainees", Some(TOKEN), enrol("ann", "Again"))
        .await;
    assert_eq!(status, 409);
    assert_eq!(error_of(&body)["error"], "conflict");
    let (status, body) = app
        .post("/api/trainees/ann/credential", Some(TOKEN), String::new())
        .await;
    assert_eq!(status, 200, "{body}");
    let fresh = error_of(&body);
    assert_eq!(fresh["id"], "ann");
    assert_ne!(
        fresh["credential"].as_str(),
        Some(credential.as_str()),
        "a new one"
    );
    let trainees = app.get_json("/api/trainees").await;
    assert_eq!(
        trainees,
        json!([{"id": "ann", "name": "Ann", "sessions": 0, "enrolled": true}])
    );
}

/// Import the fixture file: sessions `fx-a` and `fx-b`.
fn import_fixture(app: &TestApp) {
    let read = excaval::vortex::read(WIDE, "wide.csv", Some(excaval::vortex::Layout::Wide))
        .expect("reads");
    excaval::vortex::store_imported(
        &app.state.storage,
        &read.sessions,
        "wide.csv",
        &excaval::Rubric::arc_swipe(),
    )
    .expect("stored");
}

/// The keys of an object, sorted.
fn keys(v: &Value) -> Vec<&str> {
    let mut keys: Vec<_> = v
        .as_object()
        .expect("object")
        .keys()
        .map(String::as_str)
        .collect();
    keys.sort_unstable();
    keys
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_report_has_every_part_the_instructor_page_reads() {
    let app = TestApp::scoring();
    import_fixture(&app);
    let report = app.get_json("/api/sessions/fx-a").await;
    assert_eq!(
        keys(&report),
        [
            "engine",
            "events",
            "file_score",
            "goals",
            "infractions",
            "learned",
            "rubric",
            "scores",
            "series",
            "session",
            "summary",
            "time"
        ]
    );
    assert_eq!(report["session"]["id"], "fx-a");
    assert_eq!(report["session"]["source"], "imported");
    assert_eq!(keys(&report["rubric"]), ["breakdown", "expert", "total"]);
    assert!(report["rubric"]["total"].is_number());
    for d in report["rubric"]["breakdown"].as_array().expect("breakdown") {
        assert_eq!(keys(d), ["metric", "points"]);
    }
    let engine = report["engine"].as_object().expect("engine");
    for (name, v) in engine {
        assert_eq!(
            keys(v),
            ["expert_range", "source", "unit", "value", "verdict"],
            "{name}"
        );
        assert!(["below", "within", "above"].contains(&v["verdict"].as_str().expect("verdict")));
    }
    // The one set of expert ranges: the scorer's when it has one (its
    // features: ours reads torque and pace), else the paper's three.
    let torque = &report["engine"]["Engine Torque Average"];
    if torque["source"] == "paper" {
        assert_eq!(engine.len(), 3);
        assert_eq!(
            report["engine"]["Engine Average Power"]["expert_range"],
            json!([10.0, 20.0])
        );
    } else {
        assert_eq!(torque["source"], "training experts");
        assert!(engine.values().all(|v| v["source"] == "training experts"));
    }
    assert_eq!(torque["unit"], "%");
    assert_eq!(report["infractions"].as_object().map(|m| m.len()), Some(6));
    let series = report["series"].as_object().expect("series");
    assert_eq!(series.len(), Metrics::NAMES.len() + 2);
    let rows = series["time"].as_array().expect("time").len();
    assert!(rows > 0);
    for (name, column) in series {
        assert_eq!(column.as_array().map(Vec::len), Some(rows), "{name}");
    }
    let learned = &report["learned"];
    assert_eq!(
        keys(learned),
        [
            "dynamic",
            "dynamic_percentiles",
            "learned",
            "safety",
            "safety_percentiles",
            "steps"
        ]
    );
    for step in learned["steps"].as_array().expect("steps") {
        assert_eq!(
            keys(step),
            [
                "dynamic",
                "dynamic_advice",
                "kl_dynamic",
                "kl_safety",
                "r_dynamic",
                "r_safety",
                "safety",
                "safety_advice",
                "time"
            ]
        );
    }
    // A rubric-only server reports the same, learned null.
    let plain = TestApp::new();
    import_fixture(&plain);
    let report2 = plain.get_json("/api/sessions/fx-a").await;
    assert_eq!(report2["learned"], Value::Null);
    assert_eq!(report2["series"], report["series"]);
    assert_eq!(report2["rubric"], report["rubric"]);
    let (status, csv) = plain.get("/api/sessions/fx-a/csv", Some(TOKEN)).await;
    assert_eq!(status, 200);
    assert_eq!(
        csv.lines().count(),
        rows + 1,
        "a header and a row per sample"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_scoring_endpoint_scores_an_uploaded_file() {
    let app = TestApp::scoring();
    let (status, body) = app.post("/api/score", Some(TOKEN), WIDE.to_string()).await;
    assert_eq!(status, 200, "{body}");
    let v: Value = serde_json::from_str(&body).expect("json");
    let arr = v.as_array().expect("array");
    assert_eq!(arr.len(), 2);
    assert_eq!(arr[0]["session"], "fx-a");
    assert_eq!(arr[1]["rubric"], -10.0);
    for s in arr {
        assert_eq!(
            keys(s),
            ["dynamic", "learned", "points", "rubric", "safety", "session"]
        );
        for k in ["dynamic", "safety", "learned"] {
            assert!(
                s[k].as_f64().is_some_and(|x| (0.0..=100.0).contains(&x)),
                "{s}"
            );
        }
    }
    // Bad input: the reader's message, with line and column.
    let bad = WIDE.replacen("fx-a,1,-2,", "fx-a,1,x,", 1);
    let (status, body) = app.post("/api/score", Some(TOKEN), bad).await;
    assert_eq!(status, 400);
    assert!(body.contains("upload:3:3"), "{body}");
    // A rubric-only server says so.
    let (status, body) = TestApp::new()
        .post("/api/score", Some(TOKEN), WIDE.to_string())
        .await;
    assert_eq!(status, 503, "{body}");
    assert_eq!(error_of(&body)["error"], "no_scorer");
}

/// Every `$ref` in `v`.
fn refs<'a>(v: &'a Value, out: &mut Vec<&'a str>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                match (k.as_str(), x) {
                    ("$ref", Value::String(r)) => out.push(r),
                    _ => refs(x, out),
                }
            }
        }
        Value::Array(a) => a.iter().for_each(|x| refs(x, out)),
        _ => {}
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_openapi_document_parses_and_lists_every_route() {
    let app = TestApp::new();
    let (status, text) = app.get("/api/openapi.json", None).await;
    assert_eq!(status, 200);
    let spec = oas3::from_json(&text).expect("an OpenAPI document");
    spec.validate_version().expect("OpenAPI 3.1");
    assert_eq!(spec.info.title, "excaval instructor API");
    let doc: Value = serde_json::from_str(&text).expect("json");
    assert_eq!(
        doc["components"]["securitySchemes"]["bearer"],
        json!({"type": "http", "scheme": "bearer"})
    );
    // Every route of the router but the HUD's files (`/vendor/`, the static
    // folder): `api::app` registers each documented handler with its
    // operation, and this list is what it must be.
    let ops: BTreeSet<(String, String)> = spec
        .operations()
        .map(|(path, method, _)| (method.to_string(), path))
        .collect();
    let expected: BTreeSet<(String, String)> = [
        ("GET", "/api/trainees"),
        ("POST", "/api/trainees"),
        ("POST", "/api/trainees/{id}/credential"),
        ("GET", "/api/trainees/{id}/progress"),
        ("GET", "/api/sessions"),
        ("GET", "/api/sessions/{id}"),
        ("GET", "/api/sessions/{id}/csv"),
        ("POST", "/api/score"),
        ("GET", "/api/openapi.json"),
        ("GET", "/healthz"),
        ("GET", "/api/config"),
        ("GET", "/api/policies"),
        ("GET", "/metrics"),
        ("GET", "/ws"),
    ]
    .into_iter()
    .map(|(m, p)| (m.to_string(), p.to_string()))
    .collect();
    assert_eq!(ops, expected);
    // Every schema an operation refers to is in the document.
    let schemas = doc["components"]["schemas"].as_object().expect("schemas");
    let mut all = Vec::new();
    refs(&doc, &mut all);
    assert!(all.len() > 10);
    for r in all {
        let name = r
            .strip_prefix("#/components/schemas/")
            .expect("a local schema");
        assert!(schemas.contains_key(name), "{r}");
    }
    // The same document as the library builds.
    assert_eq!(
        doc,
        serde_json::to_value(excaval::api::openapi()).expect("json")
    );
}
