//! The `excaval` command line: parses arguments and dispatches to the library.

use anyhow::Context;
use clap::{Parser, Subcommand};

use excaval::operators::Style;

/// mimalloc instead of glibc's malloc. Why: under load the tick threads
/// allocate messages that the I/O threads free; with glibc those frees take
/// the tick thread's arena lock, so a preempted low-priority I/O thread can
/// stall a tick (priority inversion). mimalloc frees across threads without
/// a lock, and is faster besides.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;
use excaval::sim::SimConfig;

/// Open real-time operator-training score server for hydraulic excavators.
#[derive(Parser, Debug)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run the live training server: WebSocket sessions, instructor REST,
    /// the HUD.
    Serve(ServeArgs),
    /// Connect scripted trainees to a running server and drive each session
    /// to its end.
    Drive(DriveArgs),
    /// Run headless sessions of the Arc Swipe course: one scripted operator
    /// (`--operator`), or a seeded population of synthetic operators
    /// (`--operators N`), optionally stored in the database.
    Simulate(SimulateArgs),
    /// Import Vortex session files (wide or long layout) into the database
    /// and compare their scores with the recomputed rubric.
    Import(ImportArgs),
    /// Export stored sessions in the Vortex wide layout.
    Export(ExportArgs),
    /// Score the sessions of a Vortex wide CSV with the learned scorer.
    Score(ScoreArgs),
    /// Validate the learned scorer on held-out operators (AUROC expert vs
    /// novice, Spearman ρ with the rubric).
    Evaluate(EvaluateArgs),
}

#[derive(clap::Args, Debug)]
struct ScoreArgs {
    /// The CSV file (Vortex wide layout).
    file: std::path::PathBuf,
    /// Folder of the learned scorer's models.
    #[arg(long, env = "EXCAVAL_MODELS", default_value = "models")]
    models: std::path::PathBuf,
    /// Take the KL against the expert reference p_E or the prior N(0, I).
    #[arg(long, value_enum, default_value = "expert")]
    reference: excaval::score::ReferenceKind,
    /// Print a JSON array, one object per session.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args, Debug)]
struct EvaluateArgs {
    /// Sessions to evaluate (Vortex wide CSV); default: the synthetic
    /// population the models were trained on (40 operators, seed 7),
    /// regenerated, of which only held-out operators count.
    #[arg(long)]
    data: Option<std::path::PathBuf>,
    /// Folder of the learned scorer's models.
    #[arg(long, env = "EXCAVAL_MODELS", default_value = "models")]
    models: std::path::PathBuf,
    /// Take the KL against the expert reference p_E or the prior N(0, I).
    #[arg(long, value_enum, default_value = "expert")]
    reference: excaval::score::ReferenceKind,
    /// Also write the report to PREFIX.json and PREFIX.md.
    #[arg(long)]
    report: Option<std::path::PathBuf>,
    /// Print the figures as one JSON object.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args, Debug)]
struct ImportArgs {
    /// The CSV file.
    file: std::path::PathBuf,
    /// Its layout (default: detected from the header).
    #[arg(long, value_enum)]
    format: Option<excaval::vortex::Layout>,
    /// SQLite database file.
    #[arg(long, env = "EXCAVAL_DB", default_value = "data/excaval.db")]
    db: std::path::PathBuf,
    /// Print the report as JSON (an array, one object per session).
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args, Debug)]
#[command(group(clap::ArgGroup::new("which").required(true).args(["session", "all"])))]
struct ExportArgs {
    /// Export this session (repeatable).
    #[arg(long)]
    session: Vec<String>,
    /// Export every stored session.
    #[arg(long)]
    all: bool,
    /// Output CSV file.
    #[arg(long)]
    out: std::path::PathBuf,
    /// SQLite database file.
    #[arg(long, env = "EXCAVAL_DB", default_value = "data/excaval.db")]
    db: std::path::PathBuf,
}

#[derive(clap::Args, Debug)]
struct ServeArgs {
    /// Address to listen on.
    #[arg(long, env = "EXCAVAL_ADDR", default_value = "127.0.0.1:8080")]
    addr: std::net::SocketAddr,
    /// SQLite database file (created and migrated on first start).
    #[arg(long, env = "EXCAVAL_DB", default_value = "data/excaval.db")]
    db: std::path::PathBuf,
    /// Folder of the learned scorer's models.
    #[arg(long, env = "EXCAVAL_MODELS", default_value = "models")]
    models: std::path::PathBuf,
    /// Folder of the browser HUD, served at `/`.
    #[arg(long = "static", env = "EXCAVAL_STATIC", default_value = "static")]
    static_dir: std::path::PathBuf,
    /// Folder of the HUD's npm libraries (three.js), served at `/vendor/`.
    #[arg(
        long = "vendor",
        env = "EXCAVAL_VENDOR",
        default_value = "node_modules"
    )]
    vendor_dir: std::path::PathBuf,
    /// Instructor bearer token; when unset, one is generated on first start
    /// and stored beside the database with mode 0600.
    #[arg(long, env = "EXCAVAL_INSTRUCTOR_TOKEN", hide_env_values = true)]
    instructor_token: Option<String>,
    /// Simulation worker threads (default: one per core).
    #[arg(long, env = "EXCAVAL_WORKERS")]
    workers: Option<usize>,
    /// Run without the learned scorer (rubric scores only) instead of
    /// refusing to start when its models are missing or do not match.
    #[arg(long, env = "EXCAVAL_RUBRIC_ONLY")]
    rubric_only: bool,
    /// Niceness of the simulation (tick) threads, −20 … 19: below 0 puts
    /// session ticks ahead of everything else on the machine and needs
    /// CAP_SYS_NICE (without it they stay at 0, with a warning).
    #[arg(long, env = "EXCAVAL_TICK_NICE", default_value_t = excaval::priority::Priorities::default().tick, allow_negative_numbers = true, value_parser = clap::value_parser!(i32).range(-20..=19))]
    tick_nice: i32,
    /// Niceness of the I/O threads (WebSocket, REST, database writer),
    /// −20 … 19: above 0 lets a waking tick thread preempt them, with no
    /// privilege needed. 0 turns it off.
    #[arg(long, env = "EXCAVAL_IO_NICE", default_value_t = excaval::priority::Priorities::default().io, allow_negative_numbers = true, value_parser = clap::value_parser!(i32).range(-20..=19))]
    io_nice: i32,
    /// Let the tick threads float between CPUs instead of pinning each to
    /// one of its own.
    #[arg(long, env = "EXCAVAL_NO_PIN")]
    no_pin: bool,
}

#[derive(clap::Args, Debug)]
struct DriveArgs {
    /// WebSocket URL of the server.
    #[arg(long, env = "EXCAVAL_URL", default_value = "ws://127.0.0.1:8080/ws")]
    url: String,
    /// Scripted operator style.
    #[arg(long, env = "EXCAVAL_OPERATOR", value_enum, default_value = "smooth")]
    operator: Style,
    /// Concurrent sessions.
    #[arg(long, env = "EXCAVAL_SESSIONS", default_value_t = 1)]
    sessions: usize,
    /// Course seed of the first session (session k gets seed + k).
    #[arg(long, env = "EXCAVAL_SEED", default_value_t = 1)]
    seed: u64,
    /// Give up on a session after this many seconds.
    #[arg(long, env = "EXCAVAL_TIMEOUT", default_value_t = 900)]
    timeout: u64,
    /// Print one JSON object per session.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args, Debug)]
struct SimulateArgs {
    /// Scripted operator style (one session).
    #[arg(long, env = "EXCAVAL_OPERATOR", value_enum, default_value = "smooth")]
    operator: Style,
    /// Run a population of this many synthetic operators instead of one
    /// scripted operator.
    #[arg(long, env = "EXCAVAL_OPERATORS")]
    operators: Option<usize>,
    /// Sessions per operator of the population.
    #[arg(long, env = "EXCAVAL_SESSIONS", default_value_t = 1)]
    sessions: usize,
    /// Course seed (one operator), or seed of the whole population.
    #[arg(long, env = "EXCAVAL_SEED")]
    seed: Option<u64>,
    /// Store every session (source `synthetic`) in this SQLite database.
    #[arg(long, env = "EXCAVAL_DB")]
    db: Option<std::path::PathBuf>,
    /// Worker threads for a population (default: one per core).
    #[arg(long, env = "EXCAVAL_THREADS", default_value_t = 0)]
    threads: usize,
    /// Print JSON (an object for one operator, an array for a population)
    /// instead of a table.
    #[arg(long)]
    json: bool,
    /// Simulator configuration as a JSON file: any field of any section
    /// (course, hydraulics, engine) may be omitted and keeps its default; an
    /// unknown field or a value outside its domain is an error
    /// (docs/SIMULATOR.md, Configuration).
    #[arg(long, env = "EXCAVAL_SIM_CONFIG")]
    config: Option<std::path::PathBuf>,
}

/// The configuration in `path` (default without one), parsed and validated;
/// an error is one line naming the file and the field.
fn load_config(path: Option<&std::path::Path>) -> anyhow::Result<SimConfig> {
    let Some(p) = path else {
        return Ok(SimConfig::default());
    };
    let text = std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
    let config: SimConfig =
        serde_json::from_str(&text).map_err(|e| anyhow::anyhow!("parsing {}: {e}", p.display()))?;
    config
        .validate()
        .map_err(|e| anyhow::anyhow!("{}: invalid simulator configuration: {e}", p.display()))?;
    Ok(config)
}

fn simulate(args: SimulateArgs) -> anyhow::Result<()> {
    let config = load_config(args.config.as_deref())?;
    if let Some(operators) = args.operators {
        return simulate_population(&args, config, operators);
    }
    let seed = args.seed.unwrap_or(1);
    let summary =
        excaval::session::run(config, args.operator, seed).context("running the session")?;
    if args.json {
        println!("{}", serde_json::to_string(&summary)?);
        return Ok(());
    }
    println!(
        "operator {}  seed {}  steps {}",
        summary.operator, summary.seed, summary.steps
    );
    println!(
        "rubric score {:.0}  expert {}",
        summary.score, summary.expert
    );
    for d in &summary.breakdown {
        println!("  {:>6.0}  {}", d.points, d.metric);
    }
    let m = &summary.summary;
    for (name, value) in excaval::sim::Metrics::NAMES.iter().zip(m.values()) {
        println!("{name:>58}  {value:.3}");
    }
    Ok(())
}

fn simulate_population(
    args: &SimulateArgs,
    sim: SimConfig,
    operators: usize,
) -> anyhow::Result<()> {
    anyhow::ensure!(operators > 0, "--operators must be at least 1");
    anyhow::ensure!(args.sessions > 0, "--sessions must be at least 1");
    let storage = match &args.db {
        Some(p) => Some(excaval::storage::Storage::open(p).context("opening the database")?),
        None => None,
    };
    let config = excaval::population::PopulationConfig {
        operators,
        sessions: args.sessions,
        seed: args.seed.unwrap_or(7),
        sim,
        threads: args.threads,
    };
    let bar = excaval::progress::Bar::new("simulating", operators * args.sessions);
    let sessions = excaval::population::run(&config, &|done, _| bar.set(done))
        .context("running the population")?;
    bar.finish();
    if let Some(storage) = &storage {
        let stored = storage
            .store_synthetic(&sessions, config.seed)
            .context("storing the sessions")?;
        eprintln!("stored {stored} sessions in {}", storage.path().display());
    }
    if args.json {
        let reports: Vec<_> = sessions.iter().map(|s| s.report()).collect();
        println!("{}", serde_json::to_string(&reports)?);
        return Ok(());
    }
    println!(
        "{:>6} {:>6} {:>6} {:>7} {:>6}  status",
        "op", "skill", "score", "expert", "time"
    );
    for s in &sessions {
        println!(
            "{:>6} {:>6.3} {:>6.0} {:>7} {:>6.0}  {}",
            s.operator,
            s.skill,
            s.summary.score,
            s.summary.expert,
            s.summary.summary.exercise_time,
            s.summary.status
        );
    }
    let experts = sessions.iter().filter(|s| s.summary.expert).count();
    let skill: Vec<f64> = sessions.iter().map(|s| s.skill).collect();
    let score: Vec<f64> = sessions.iter().map(|s| s.summary.score).collect();
    println!(
        "experts {experts} of {} ({:.0} %); Spearman(skill, score) {:.3}",
        sessions.len(),
        100.0 * experts as f64 / sessions.len() as f64,
        excaval::population::spearman(&skill, &score).unwrap_or(f64::NAN)
    );
    Ok(())
}

fn import(args: ImportArgs) -> anyhow::Result<()> {
    let name = args.file.display().to_string();
    let text = std::fs::read_to_string(&args.file).with_context(|| format!("reading {name}"))?;
    let read = excaval::vortex::read(&text, &name, args.format)?;
    for w in &read.warnings {
        tracing::warn!("{w}");
    }
    let storage = excaval::storage::Storage::open(&args.db).context("opening the database")?;
    let report = storage
        .store_imported(&read.sessions, &name, &excaval::Rubric::arc_swipe())
        .context("storing the sessions (nothing was stored)")?;
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
        return Ok(());
    }
    for s in &report {
        let file = s.file_score.map_or("—".to_string(), |f| format!("{f:.0}"));
        let verdict = if s.disagrees() { "DISAGREES" } else { "agrees" };
        println!(
            "{}  rows {}  file score {file}  recomputed {:.0}  {verdict}",
            s.id, s.rows, s.recomputed
        );
        if s.disagrees() {
            for d in &s.breakdown {
                println!("    {:>6.0}  {}", d.points, d.metric);
            }
            if !s.not_judged.is_empty() {
                println!(
                    "    not in the file, not judged: {}",
                    s.not_judged.join("; ")
                );
            }
        }
    }
    let disagreements = report.iter().filter(|s| s.disagrees()).count();
    println!(
        "imported {} sessions into {}; {disagreements} disagree with the recomputed rubric",
        report.len(),
        args.db.display()
    );
    Ok(())
}

fn export(args: ExportArgs) -> anyhow::Result<()> {
    let storage = excaval::storage::Storage::open(&args.db).context("opening the database")?;
    let ids = if args.all {
        storage.session_ids()?
    } else {
        args.session.clone()
    };
    let mut sessions = Vec::with_capacity(ids.len());
    for id in &ids {
        let s = storage
            .export_session(id)?
            .with_context(|| format!("no session {id} in {}", args.db.display()))?;
        sessions.push(s);
    }
    let text = excaval::vortex::write_wide(&sessions);
    std::fs::write(&args.out, text).with_context(|| format!("writing {}", args.out.display()))?;
    eprintln!(
        "exported {} sessions to {}",
        sessions.len(),
        args.out.display()
    );
    Ok(())
}

fn read_wide_file(path: &std::path::Path) -> anyhow::Result<excaval::vortex::ReadFile> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {name}"))?;
    let read = excaval::vortex::read(&text, &name, Some(excaval::vortex::Layout::Wide))?;
    for w in &read.warnings {
        tracing::warn!("{w}");
    }
    Ok(read)
}

fn score(args: ScoreArgs) -> anyhow::Result<()> {
    let scorer = excaval::score::Scorer::load_with(&args.models, args.reference)
        .context("loading the learned scorer")?;
    let read = read_wide_file(&args.file)?;
    let out = scorer
        .score_vortex(&read.sessions)
        .context("scoring the sessions")?;
    if args.json {
        println!("{}", serde_json::to_string(&out)?);
        return Ok(());
    }
    for s in &out {
        println!(
            "{}  dynamic {:5.1}  safety {:5.1}  learned {:5.1}  rubric {:4.0}  ({} points)",
            s.session, s.dynamic, s.safety, s.learned, s.rubric, s.points
        );
    }
    Ok(())
}

/// The population `make models` trains on.
const MODEL_POPULATION: (usize, u64) = (40, 7);

fn evaluate(args: EvaluateArgs) -> anyhow::Result<()> {
    use excaval::score::evaluate::LabelledSession;
    let scorer = excaval::score::Scorer::load_with(&args.models, args.reference)
        .context("loading the learned scorer")?;
    let (sessions, title) = match &args.data {
        Some(path) => {
            let read = read_wide_file(path)?;
            let rubric = excaval::Rubric::arc_swipe();
            let sessions: Vec<LabelledSession> = read
                .sessions
                .iter()
                .map(|s| LabelledSession::from_vortex(s, &rubric))
                .collect();
            (sessions, format!("Evaluation on {}", path.display()))
        }
        None => {
            let (operators, seed) = MODEL_POPULATION;
            let config = excaval::population::PopulationConfig {
                operators,
                seed,
                ..Default::default()
            };
            let bar = excaval::progress::Bar::new("simulating", operators);
            let pop = excaval::population::run(&config, &|done, _| bar.set(done))
                .context("running the population")?;
            bar.finish();
            let sessions = pop
                .iter()
                .map(|s| LabelledSession::from_synthetic(s, seed))
                .collect();
            (
                sessions,
                format!(
                    "Evaluation on the synthetic population ({operators} operators, seed {seed})"
                ),
            )
        }
    };
    let eval = excaval::score::evaluate::evaluate(&scorer, &sessions).context("evaluating")?;
    if let Some(prefix) = &args.report {
        let json_path = prefix.with_extension("json");
        let md_path = prefix.with_extension("md");
        std::fs::write(&json_path, serde_json::to_string_pretty(&eval)?)
            .with_context(|| format!("writing {}", json_path.display()))?;
        std::fs::write(&md_path, eval.markdown(&title))
            .with_context(|| format!("writing {}", md_path.display()))?;
    }
    if args.json {
        let mut v = serde_json::to_value(&eval)?;
        if let Some(o) = v.as_object_mut() {
            o.remove("per_session");
        }
        println!("{v}");
    } else {
        print!("{}", eval.markdown(&title));
    }
    Ok(())
}

async fn serve(args: ServeArgs) -> anyhow::Result<()> {
    let mut live = excaval::live::LiveConfig::default();
    if let Some(w) = args.workers {
        live.workers = w.max(1);
    }
    live.priorities = excaval::priority::Priorities {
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
    };
    let mut server = excaval::server::Server::start(config)
        .await
        .context("starting the server")?;
    let stopper = server.stopper();
    tokio::spawn(async move {
        shutdown_signal().await;
        if let Some(s) = stopper {
            let _ = s.send(());
        }
    });
    server.wait().await.context("serving")?;
    Ok(())
}

/// Ctrl-C or SIGTERM.
async fn shutdown_signal() {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{signal, SignalKind};
        if let Ok(mut term) = signal(SignalKind::terminate()) {
            tokio::select! {
                _ = tokio::signal::ctrl_c() => {}
                _ = term.recv() => {}
            }
            return;
        }
    }
    let _ = tokio::signal::ctrl_c().await;
}

async fn drive(args: DriveArgs) -> anyhow::Result<()> {
    let config = excaval::drive::DriveConfig {
        url: args.url,
        style: args.operator,
        sessions: args.sessions.max(1),
        seed: args.seed,
        timeout: std::time::Duration::from_secs(args.timeout),
    };
    let done = excaval::drive::run(&config).await.context("driving")?;
    for s in &done {
        if args.json {
            println!("{}", serde_json::to_string(s)?);
        } else {
            println!(
                "{} {} score {:.0} steps {} states {}",
                s.session_id, s.status, s.score, s.steps, s.states
            );
        }
    }
    Ok(())
}

fn main() -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
    // The server's runtime threads (WebSocket, REST, blocking pool) run at
    // the I/O niceness; the main thread, which spawns the tick threads, stays
    // at the process's so they can keep or raise theirs.
    let runtime = |io_nice: i32| {
        tokio::runtime::Builder::new_multi_thread()
            .enable_all()
            .on_thread_start(move || {
                if io_nice != 0 {
                    excaval::priority::apply(io_nice, "async runtime");
                }
            })
            .build()
            .context("starting tokio")
    };
    match Cli::parse().command {
        Command::Serve(a) => runtime(a.io_nice)?.block_on(serve(a)),
        Command::Drive(a) => runtime(0)?.block_on(drive(a)),
        Command::Simulate(a) => simulate(a),
        Command::Import(a) => import(a),
        Command::Export(a) => export(a),
        Command::Score(a) => score(a),
        Command::Evaluate(a) => evaluate(a),
    }
}
