//! Shared helpers: configurations, setpoint scripts, a test server on a
//! socket ([`TestServer`]) and the app without one ([`TestApp`]).

use excaval::sim::course::CourseParams;
use excaval::sim::hydraulics::HydraulicSpec;
use excaval::sim::kinematics::solve_arm;
use excaval::sim::machine::JOINT_LIMITS;
use excaval::{Setpoints, Sim, SimConfig};
use nalgebra::Vector2;

pub use excaval::sim::metrics::INFRACTION_COUNTERS as COUNTERS;

/// Swing angle the one-gate machine starts at, rad: turned away from the gate.
pub const ONE_GATE_START_SWING: f64 = -1.2;

/// A course of one gate straight ahead (φ = 0, r = 6.5 m, poles at 5.0 m
/// and 8.0 m on the +x axis, 2.0 m tall), no jitter; the machine starts
/// swung away from it.
pub fn one_gate_config() -> SimConfig {
    let d = SimConfig::default();
    SimConfig {
        initial_joints: [
            ONE_GATE_START_SWING,
            d.initial_joints[1],
            d.initial_joints[2],
            d.initial_joints[3],
        ],
        course: CourseParams {
            gates: 1,
            arcs: 1,
            arc_sizes: Vec::new(),
            heading: 0.0,
            jitter: [0.0, 0.0],
            pole_height: [2.0, 2.0],
            ..CourseParams::front_sweep()
        },
        ..d
    }
}

/// Joint targets `[swing, boom, stick, bucket]` putting the teeth at polar
/// angle `phi`, radius `r`, height `z`, bucket pointing nearly down.
pub fn joint_targets(phi: f64, r: f64, z: f64) -> [f64; 4] {
    let arm = solve_arm(Vector2::new(r, z), -1.45).expect("target within reach");
    let mut q = [phi, arm[0], arm[1], arm[2]];
    for i in 1..4 {
        q[i] = q[i].clamp(JOINT_LIMITS[i][0], JOINT_LIMITS[i][1]);
    }
    q
}

/// Proportional setpoints toward joint targets, each limited to `max`, with
/// a step over the valves' dead band so small errors still close.
pub fn toward(sim: &Sim, target: &[f64; 4], max: f64) -> Setpoints {
    let hyd = HydraulicSpec::default();
    let j = &sim.output().joints;
    Setpoints::new(std::array::from_fn(|i| {
        let e = target[i] - j[i].angle;
        let kick = if e.abs() > 0.002 {
            (hyd.dead_band + 0.005) * e.signum()
        } else {
            0.0
        };
        // The house's inertia against its swing torque limit asks for a
        // gentler swing gain than the arm's.
        let gain = if i == 0 { 0.8 } else { 2.0 };
        (kick + gain * e / hyd.max_speed[i]).clamp(-max, max)
    }))
}

/// Step toward `target` for `seconds` with setpoints limited to `max`.
pub fn drive_to(sim: &mut Sim, target: &[f64; 4], max: f64, seconds: f64) {
    let n = (seconds / sim.config().dt).round() as usize;
    for _ in 0..n {
        let sp = toward(sim, target, max);
        sim.step(&sp);
    }
}

/// Step with fixed setpoints for `seconds`.
pub fn hold(sim: &mut Sim, sp: Setpoints, seconds: f64) {
    let n = (seconds / sim.config().dt).round() as usize;
    for _ in 0..n {
        sim.step(&sp);
    }
}

/// Current value of a metric by its Vortex name.
pub fn metric(sim: &Sim, name: &str) -> f64 {
    sim.output().metrics.get(name).expect("known metric")
}

/// A server on an ephemeral port with a fresh database.
pub struct TestServer {
    /// The running server.
    pub server: excaval::server::Server,
    /// Its data folder (kept alive for the test).
    pub dir: tempfile::TempDir,
}

/// The instructor token test servers use.
pub const TOKEN: &str = "test-instructor-token";

/// Server configuration for tests: port 0, database under `dir`.
pub fn serve_config(dir: &std::path::Path) -> excaval::server::ServeConfig {
    excaval::server::ServeConfig {
        addr: "127.0.0.1:0".parse().expect("addr"),
        db: dir.join("excaval.db"),
        static_dir: std::path::PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/static")),
        vendor_dir: std::path::PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/node_modules")),
        instructor_token: Some(TOKEN.into()),
        // Four times real time keeps whole sessions short in tests.
        live: excaval::live::LiveConfig {
            workers: 2,
            speedup: 4.0,
            scorer: Some(scorer()),
            ..Default::default()
        },
        // Most tests are about sessions, not identity: open enrolment
        // (tests/it/security.rs covers enrolment and credentials).
        open_enrolment: true,
        allowed_origins: Vec::new(),
        limits: excaval::api::connections::ConnectionLimits::default(),
        // None: tests/it/pilot.rs puts policies in a folder of its own.
        policies: dir.join("policies"),
    }
}

/// The committed learned scorer.
pub fn scorer() -> excaval::score::Scorer {
    excaval::score::Scorer::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/models"
    )))
    .expect("the committed models load")
}

/// POST `body` to `url`.
pub async fn post(url: &str, token: Option<&str>, body: String) -> (u16, String) {
    let mut req = reqwest::Client::new().post(url).body(body);
    if let Some(t) = token {
        req = req.bearer_auth(t);
    }
    let resp = req.send().await.expect("request");
    let status = resp.status().as_u16();
    (status, resp.text().await.expect("body"))
}

/// Start a test server.
pub async fn start_server() -> TestServer {
    let dir = tempfile::tempdir().expect("tmp");
    let server = excaval::server::Server::start(serve_config(dir.path()))
        .await
        .expect("server starts");
    TestServer { server, dir }
}

impl TestServer {
    /// Wait until the server has committed what it has queued (its
    /// writer's `flush`).
    pub async fn server_flush(&self) {
        self.server.flush().await.expect("the writer flushes");
    }

    /// `http://addr` + `path`.
    pub fn url(&self, path: &str) -> String {
        format!("http://{}{path}", self.server.addr)
    }
    /// The WebSocket URL.
    pub fn ws(&self) -> String {
        format!("ws://{}/ws", self.server.addr)
    }
}

/// The app without a socket: [`excaval::api::app`] on a fresh database,
/// called with `tower::ServiceExt::oneshot`.
pub struct TestApp {
    /// The state every request gets.
    pub state: excaval::api::AppState,
    /// Its data folder, kept alive for the test.
    _dir: tempfile::TempDir,
}

impl TestApp {
    /// A rubric-only app with open enrolment.
    pub fn new() -> Self {
        Self::with_scorer(None)
    }

    /// An app with the committed learned scorer.
    pub fn scoring() -> Self {
        Self::with_scorer(Some(scorer()))
    }

    fn with_scorer(scorer: Option<excaval::score::Scorer>) -> Self {
        use std::sync::Arc;
        let dir = tempfile::tempdir().expect("tmp");
        let config = serve_config(dir.path());
        let storage = excaval::storage::Storage::open(&config.db).expect("db");
        let writer = excaval::storage::Writer::start(&storage).expect("writer");
        let live = excaval::live::LiveConfig {
            workers: 1,
            ..Default::default()
        };
        let state = excaval::api::AppState {
            storage: storage.clone(),
            writer: writer.clone(),
            hub: excaval::live::Hub::start(live, writer),
            instructor_token: Arc::new(TOKEN.to_string()),
            static_dir: config.static_dir,
            vendor_dir: config.vendor_dir,
            scorer,
            admission: excaval::api::admission::Admission::new(storage, true),
            allowed_origins: Arc::new(Vec::new()),
            connections: Arc::default(),
        };
        Self { state, _dir: dir }
    }

    /// Answer `request`: status, headers and body.
    pub async fn call(
        &self,
        request: axum::http::Request<axum::body::Body>,
    ) -> (u16, axum::http::HeaderMap, String) {
        use tower::ServiceExt;
        let resp = excaval::api::app(self.state.clone())
            .oneshot(request)
            .await
            .expect("the router is infallible");
        let status = resp.status().as_u16();
        let headers = resp.headers().clone();
        let body = axum::body::to_bytes(resp.into_body(), usize::MAX)
            .await
            .expect("body");
        (
            status,
            headers,
            String::from_utf8(body.to_vec()).expect("utf-8"),
        )
    }

    /// `method path` with an optional bearer token and a body: status and body.
    pub async fn send(
        &self,
        method: &str,
        path: &str,
        token: Option<&str>,
        body: String,
    ) -> (u16, String) {
        let mut req = axum::http::Request::builder().method(method).uri(path);
        if let Some(t) = token {
            req = req.header("authorization", format!("Bearer {t}"));
        }
        let req = req.body(axum::body::Body::from(body)).expect("request");
        let (status, _, body) = self.call(req).await;
        (status, body)
    }

    /// GET `path` with an optional bearer token: status and body.
    pub async fn get(&self, path: &str, token: Option<&str>) -> (u16, String) {
        self.send("GET", path, token, String::new()).await
    }

    /// GET `path` as the instructor, expecting 200: the body as JSON.
    pub async fn get_json(&self, path: &str) -> serde_json::Value {
        let (status, body) = self.get(path, Some(TOKEN)).await;
        assert_eq!(status, 200, "{path}: {body}");
        serde_json::from_str(&body).expect("json")
    }

    /// POST `body` to `path` with an optional bearer token: status and body.
    pub async fn post(&self, path: &str, token: Option<&str>, body: String) -> (u16, String) {
        self.send("POST", path, token, body).await
    }

    /// Queue `ops` and wait until they are committed.
    pub async fn write(&self, ops: Vec<excaval::storage::WriteOp>) {
        for op in ops {
            self.state.writer.send(op).expect("queued");
        }
        let writer = self.state.writer.clone();
        tokio::task::spawn_blocking(move || writer.flush())
            .await
            .expect("no panic")
            .expect("flushed");
    }
}

/// GET `url` with an optional bearer token: status and body.
pub async fn get(url: &str, token: Option<&str>) -> (u16, String) {
    let mut req = reqwest::Client::new().get(url);
    if let Some(t) = token {
        req = req.bearer_auth(t);
    }
    let resp = req.send().await.expect("request");
    let status = resp.status().as_u16();
    (status, resp.text().await.expect("body"))
}

/// Run the `excaval` binary with `args` from the repository root (so it
/// finds `models/`), without backtraces in its messages.
pub fn excaval(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_excaval"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env_remove("RUST_BACKTRACE")
        .output()
        .expect("runs")
}

/// Assert that a command run by [`excaval`] succeeded, showing its stderr.
pub fn succeeded(out: &std::process::Output) {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// An `excaval serve` child process that has logged its address.
pub struct SpawnedServer {
    /// The process.
    pub child: std::process::Child,
    /// The address it listens on, `host:port`.
    pub addr: String,
    /// Its log lines up to and including the one with the address.
    pub startup: Vec<String>,
    /// The rest of its log, read on a thread so the child never blocks on
    /// a full pipe; complete once the child has exited.
    pub rest: std::thread::JoinHandle<Vec<String>>,
}

/// Spawn `command` (an `excaval serve` on an ephemeral port, as the caller
/// builds it) with its log on a pipe, and wait for the line naming its
/// address (`addr=`).
pub fn spawn_serve(mut command: std::process::Command) -> SpawnedServer {
    use std::io::{BufRead, BufReader};
    let mut child = command
        .env("RUST_LOG", "info")
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawns");
    let stderr = child.stderr.take().expect("stderr");
    let mut lines = BufReader::new(stderr).lines();
    let mut startup = Vec::new();
    let addr = loop {
        let line = lines
            .next()
            .expect("server logs its address")
            .expect("utf-8");
        let addr = line
            .split("addr=")
            .nth(1)
            .map(|rest| rest.split_whitespace().next().expect("address").to_string());
        startup.push(line);
        if let Some(addr) = addr {
            break addr;
        }
    };
    let rest = std::thread::spawn(move || lines.map_while(Result::ok).collect());
    SpawnedServer {
        child,
        addr,
        startup,
        rest,
    }
}
