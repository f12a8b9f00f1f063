//! The `excaval` command line (binary only): one file per command, each
//! with its flags (clap derive, every flag with `env` and help) and a
//! function that calls the library.

mod bearings;
mod drive;
mod evaluate;
mod export;
mod fidelity;
mod import;
mod ppo;
mod ppo_guided;
mod ppo_runs;
mod progress;
mod rubric_check;
mod score;
mod serve;
mod simulate;

use anyhow::Context;
use clap::{Parser, Subcommand};

/// Open real-time operator-training score server for hydraulic excavators.
#[derive(Parser, Debug)]
#[command(version, about)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run the live training server: WebSocket sessions, instructor REST,
    /// the HUD.
    Serve(serve::ServeArgs),
    /// Connect scripted trainees to a running server and drive each session
    /// to its end.
    Drive(drive::DriveArgs),
    /// Run headless sessions of the Arc Swipe course: one scripted operator
    /// (`--operator`), or a seeded population of synthetic operators
    /// (`--operators N`), optionally stored in the database.
    Simulate(simulate::SimulateArgs),
    /// Import Vortex session files (wide or long layout) into the database
    /// and compare their scores with the recomputed rubric.
    Import(import::ImportArgs),
    /// Replay a Vortex file's rows through the rubric and compare its
    /// per-step score deltas with the file's, step by step.
    RubricCheck(rubric_check::RubricCheckArgs),
    /// Export stored sessions in the Vortex wide layout.
    Export(export::ExportArgs),
    /// Score the sessions of a Vortex wide CSV with the learned scorer.
    Score(score::ScoreArgs),
    /// Validate the learned scorer on held-out operators (AUROC expert vs
    /// novice, Spearman ρ with the rubric).
    Evaluate(evaluate::EvaluateArgs),
    /// Compare a synthetic population with the real sessions of a Vortex
    /// file: per-session features and relations side by side, optionally as
    /// a Markdown report with plots.
    Fidelity(fidelity::FidelityArgs),
    /// Read the real course's layout from a Vortex file: the arm's bearing
    /// at every goal, from the track ground pressures.
    Bearings(bearings::BearingsArgs),
    /// Offline PPO: train a policy in the simulator with the learned score
    /// as reward, and evaluate it.
    #[command(subcommand)]
    Ppo(ppo::PpoCommand),
}

/// The database flag every storing command shares.
#[derive(clap::Args, Debug)]
pub struct DbArg {
    /// SQLite database file (created and migrated on first use).
    #[arg(long, env = "EXCAVAL_DB", default_value = "data/excaval.db")]
    pub db: std::path::PathBuf,
}

/// The learned scorer's flags.
#[derive(clap::Args, Debug)]
pub struct ModelArgs {
    /// Folder of the learned scorer's models.
    #[arg(long, env = "EXCAVAL_MODELS", default_value = "models")]
    pub models: std::path::PathBuf,
    /// Take the KL against the expert reference p_E (`expert`) or the prior
    /// N(0, I) (`prior`).
    #[arg(long, default_value = "expert", value_parser = choice::<excaval::score::ReferenceKind>(excaval::score::ReferenceKind::NAMES))]
    pub reference: excaval::score::ReferenceKind,
}

/// A clap parser for a library type named by one of `names` (its
/// `FromStr` accepts exactly those): `--help` lists them, and the library
/// needs no clap derive.
pub fn choice<T>(names: &'static [&'static str]) -> impl clap::builder::TypedValueParser<Value = T>
where
    T: std::str::FromStr + Clone + Send + Sync + 'static,
{
    use clap::builder::TypedValueParser;
    clap::builder::PossibleValuesParser::new(names)
        .try_map(|s| s.parse::<T>().map_err(|_| format!("unknown value {s}")))
}

/// Parse the command line and run the command.
pub fn run() -> anyhow::Result<()> {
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
                    excaval::live::priority::apply(io_nice, "async runtime");
                }
            })
            .build()
            .context("starting tokio")
    };
    match Cli::parse().command {
        Command::Serve(a) => runtime(a.io_nice)?.block_on(serve::serve(a)),
        Command::Drive(a) => runtime(0)?.block_on(drive::drive(a)),
        Command::Simulate(a) => simulate::simulate(a),
        Command::Import(a) => import::import(a),
        Command::Export(a) => export::export(a),
        Command::RubricCheck(a) => rubric_check::rubric_check(a),
        Command::Score(a) => score::score(a),
        Command::Ppo(c) => ppo::ppo(c),
        Command::Evaluate(a) => evaluate::evaluate(a),
        Command::Fidelity(a) => fidelity::fidelity(a),
        Command::Bearings(a) => bearings::bearings(a),
    }
}
