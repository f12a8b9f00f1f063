//! The `excaval` command line: parses arguments and dispatches to the library.

use anyhow::Context;
use clap::{Parser, Subcommand};

use excaval::operators::Style;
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
    /// Run one headless session of the default Arc Swipe course with a
    /// scripted operator and print its summary.
    Simulate(SimulateArgs),
}

#[derive(clap::Args, Debug)]
struct SimulateArgs {
    /// Scripted operator style.
    #[arg(long, env = "EXCAVAL_OPERATOR", value_enum, default_value = "smooth")]
    operator: Style,
    /// Course seed.
    #[arg(long, env = "EXCAVAL_SEED", default_value_t = 1)]
    seed: u64,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
    /// Simulator configuration as a JSON file (any field may be omitted).
    #[arg(long, env = "EXCAVAL_SIM_CONFIG")]
    config: Option<std::path::PathBuf>,
}

fn load_config(path: Option<&std::path::Path>) -> anyhow::Result<SimConfig> {
    let Some(p) = path else {
        return Ok(SimConfig::default());
    };
    let text = std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
    serde_json::from_str(&text).with_context(|| format!("parsing {}", p.display()))
}

fn simulate(args: SimulateArgs) -> anyhow::Result<()> {
    let config = load_config(args.config.as_deref())?;
    let summary =
        excaval::session::run(config, args.operator, args.seed).context("running the session")?;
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

fn main() -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    match Cli::parse().command {
        Command::Simulate(a) => simulate(a),
    }
}
