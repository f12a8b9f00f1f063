//! `excaval serve`: the live training server until SIGTERM or ctrl-c.

use anyhow::Context;

#[derive(clap::Args, Debug)]
pub struct ServeArgs {
    /// Address to listen on.
    #[arg(long, env = "EXCAVAL_ADDR", default_value = "127.0.0.1:8080")]
    pub addr: std::net::SocketAddr,
    /// SQLite database file (created and migrated on first start).
    #[arg(long, env = "EXCAVAL_DB", default_value = "data/excaval.db")]
    pub db: std::path::PathBuf,
    /// Folder of the learned scorer's models.
    #[arg(long, env = "EXCAVAL_MODELS", default_value = "models")]
    pub models: std::path::PathBuf,
    /// Folder of trained policies (`*.json` policy files of `excaval ppo
    /// train`) a trainee may watch drive a session, named by file stem;
    /// read at start: a file that does not load is left out with a warning,
    /// a missing folder means none.
    #[arg(long, env = "EXCAVAL_POLICIES", default_value = "models/policies")]
    pub policies: std::path::PathBuf,
    /// Folder of the browser HUD, served at `/`.
    #[arg(long = "static", env = "EXCAVAL_STATIC", default_value = "static")]
    pub static_dir: std::path::PathBuf,
    /// Folder of the HUD's npm libraries (three.js), served at `/vendor/`.
    #[arg(
        long = "vendor",
        env = "EXCAVAL_VENDOR",
        default_value = "node_modules"
    )]
    pub vendor_dir: std::path::PathBuf,
    /// Instructor bearer token; when unset, one is generated on first start
    /// and stored beside the database with mode 0600.
    #[arg(long, env = "EXCAVAL_INSTRUCTOR_TOKEN", hide_env_values = true)]
    pub instructor_token: Option<String>,
    /// Simulation worker threads (default: one per core).
    #[arg(long, env = "EXCAVAL_WORKERS")]
    pub workers: Option<usize>,
    /// Run without the learned scorer (rubric scores only) instead of
    /// refusing to start when its models are missing or do not match.
    #[arg(long, env = "EXCAVAL_RUBRIC_ONLY")]
    pub rubric_only: bool,
    /// Niceness of the simulation (tick) threads, −20 … 19: below 0 puts
    /// session ticks ahead of everything else on the machine and needs
    /// CAP_SYS_NICE (without it they stay at 0, with a warning).
    #[arg(long, env = "EXCAVAL_TICK_NICE", default_value_t = excaval::live::priority::Priorities::default().tick, allow_negative_numbers = true, value_parser = clap::value_parser!(i32).range(-20..=19))]
    pub tick_nice: i32,
    /// Niceness of the I/O threads (WebSocket, REST, database writer),
    /// −20 … 19: above 0 lets a waking tick thread preempt them, with no
    /// privilege needed. 0 turns it off.
    #[arg(long, env = "EXCAVAL_IO_NICE", default_value_t = excaval::live::priority::Priorities::default().io, allow_negative_numbers = true, value_parser = clap::value_parser!(i32).range(-20..=19))]
    pub io_nice: i32,
    /// Let the tick threads float between CPUs instead of pinning each to
    /// one of its own.
    #[arg(long, env = "EXCAVAL_NO_PIN")]
    pub no_pin: bool,
    /// Admit trainees who are not enrolled (demos, load tests): any
    /// trainee id opens sessions without a credential, except enrolled
    /// trainees, who always need theirs. Off: instructors enrol trainees
    /// (POST /api/trainees or the instructor page) and hand out credentials.
    #[arg(long, env = "EXCAVAL_OPEN_ENROLMENT")]
    pub open_enrolment: bool,
    /// Origins besides the server's own whose pages may open sessions,
    /// comma-separated (e.g. `https://hud.example.org`; `*` allows any).
    #[arg(long, env = "EXCAVAL_ALLOWED_ORIGINS", value_delimiter = ',')]
    pub allowed_origins: Vec<String>,
    /// Most sessions open at once; a `hello` beyond it gets a `capacity` error.
    #[arg(long, env = "EXCAVAL_MAX_SESSIONS", default_value_t = excaval::live::LiveConfig::default().max_sessions)]
    pub max_sessions: usize,
    /// Most open connections (HTTP and WebSocket); lowered at start to fit
    /// the open-file limit (raised to its hard limit first).
    #[arg(long, env = "EXCAVAL_MAX_CONNECTIONS", default_value_t = excaval::api::connections::ConnectionLimits::default().max_connections)]
    pub max_connections: usize,
    /// Seconds a client may take to send a request's headers.
    #[arg(long, env = "EXCAVAL_HEADER_TIMEOUT", default_value_t = excaval::api::connections::ConnectionLimits::default().header_timeout.as_secs_f64())]
    pub header_timeout: f64,
    /// Seconds a connection may stay open with no request in flight.
    #[arg(long, env = "EXCAVAL_IDLE_TIMEOUT", default_value_t = excaval::api::connections::ConnectionLimits::default().idle_timeout.as_secs_f64())]
    pub idle_timeout: f64,
}

pub async fn serve(args: ServeArgs) -> anyhow::Result<()> {
    let mut live = excaval::live::LiveConfig {
        max_sessions: args.max_sessions,
        ..Default::default()
    };
    if let Some(w) = args.workers {
        live.workers = w.max(1);
    }
    let seconds = |what: &str, s: f64| {
        if s.is_finite() && (0.001..=86_400.0).contains(&s) {
            Ok(std::time::Duration::from_secs_f64(s))
        } else {
            Err(anyhow::anyhow!(
                "--{what} must be 0.001 … 86400 s (got {s})"
            ))
        }
    };
    let limits = excaval::api::connections::ConnectionLimits {
        max_connections: args.max_connections.max(1),
        header_timeout: seconds("header-timeout", args.header_timeout)?,
        idle_timeout: seconds("idle-timeout", args.idle_timeout)?,
    };
    live.priorities = excaval::live::priority::Priorities {
        tick: args.tick_nice,
        io: args.io_nice,
        pin_ticks: !args.no_pin,
    };
    if args.rubric_only {
        tracing::warn!("--rubric-only: the learned scorer is not loaded, rubric scores only");
    } else {
        let scorer = excaval::score::Scorer::load(&args.models).with_context(|| {
            format!(
                "loading the learned scorer from {} (pass --rubric-only to run without it)",
                args.models.display()
            )
        })?;
        tracing::info!(models = %args.models.display(), "learned scorer loaded");
        live.scorer = Some(scorer);
    }
    let config = excaval::server::ServeConfig {
        addr: args.addr,
        db: args.db,
        static_dir: args.static_dir,
        vendor_dir: args.vendor_dir,
        instructor_token: args.instructor_token,
        live,
        open_enrolment: args.open_enrolment,
        allowed_origins: args.allowed_origins,
        limits,
        policies: args.policies,
    };
    // Registered before the server starts (and logs its address): a SIGTERM
    // that comes right after the address line must find our handler, not the
    // default action that kills the process without a flush.
    let shutdown = ShutdownSignal::install().context("installing the SIGTERM/ctrl-c handlers")?;
    let mut server = excaval::server::Server::start(config)
        .await
        .context("starting the server")?;
    let stopper = server.stopper();
    tokio::spawn(async move {
        shutdown.recv().await;
        if let Some(s) = stopper {
            let _ = s.send(());
        }
    });
    server.wait().await.context("serving")?;
    Ok(())
}

/// The process's shutdown signals (SIGTERM and ctrl-c), registered when
/// installed — not when first awaited, as `tokio::signal::ctrl_c()` would.
struct ShutdownSignal {
    #[cfg(unix)]
    terminate: tokio::signal::unix::Signal,
    #[cfg(unix)]
    interrupt: tokio::signal::unix::Signal,
}

impl ShutdownSignal {
    /// Register both handlers now; needs the tokio runtime.
    fn install() -> std::io::Result<Self> {
        #[cfg(unix)]
        {
            use tokio::signal::unix::{signal, SignalKind};
            Ok(Self {
                terminate: signal(SignalKind::terminate())?,
                interrupt: signal(SignalKind::interrupt())?,
            })
        }
        #[cfg(not(unix))]
        Ok(Self {})
    }

    /// The first SIGTERM or ctrl-c.
    async fn recv(mut self) {
        #[cfg(unix)]
        tokio::select! {
            _ = self.terminate.recv() => {}
            _ = self.interrupt.recv() => {}
        }
        #[cfg(not(unix))]
        let _ = tokio::signal::ctrl_c().await;
    }
}
