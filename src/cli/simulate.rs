//! `excaval simulate`: headless sessions, one scripted operator or a synthetic population.

use anyhow::Context;

use excaval::operators::Style;
use excaval::sim::SimConfig;

#[derive(clap::Args, Debug)]
pub struct SimulateArgs {
    /// Scripted operator style (one session).
    #[arg(long, env = "EXCAVAL_OPERATOR", default_value = "smooth", value_parser = super::choice::<Style>(Style::NAMES))]
    pub operator: Style,
    /// Run a population of this many synthetic operators instead of one
    /// scripted operator.
    #[arg(long, env = "EXCAVAL_OPERATORS")]
    pub operators: Option<usize>,
    /// Sessions per operator of the population.
    #[arg(long, env = "EXCAVAL_SESSIONS", default_value_t = excaval::operators::population::DEFAULT_SESSIONS)]
    pub sessions: usize,
    /// Course seed (one operator), or seed of the whole population.
    #[arg(long, env = "EXCAVAL_SEED")]
    pub seed: Option<u64>,
    /// Store every session (source `synthetic`) in this SQLite database.
    #[arg(long, env = "EXCAVAL_DB")]
    pub db: Option<std::path::PathBuf>,
    /// Scale of the synthetic operators' arc-radius misjudgement: 1 as
    /// the skill profiles define it (0.15 of the radius at the novice end;
    /// the default), 0 none (the population `make models` trains the
    /// committed models on).
    #[arg(long, env = "EXCAVAL_MISJUDGEMENT", default_value_t = excaval::operators::population::PopulationConfig::default().misjudgement)]
    pub misjudgement: f64,
    /// Worker threads for a population (default: one per core).
    #[arg(long, env = "EXCAVAL_THREADS", default_value_t = 0)]
    pub threads: usize,
    /// Print JSON (an object for one operator, an array for a population)
    /// instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Simulator configuration as a JSON file: any field of any section
    /// (course, hydraulics, engine) may be omitted and keeps its default; an
    /// unknown field or a value outside its domain is an error
    /// (docs/SIMULATOR.md, Configuration).
    #[arg(long, env = "EXCAVAL_SIM_CONFIG")]
    pub config: Option<std::path::PathBuf>,
}

/// The configuration in `path` (default without one), parsed and validated;
/// an error is one line naming the file and the field.
pub(super) fn load_config(path: Option<&std::path::Path>) -> anyhow::Result<SimConfig> {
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

pub fn simulate(args: SimulateArgs) -> anyhow::Result<()> {
    let config = load_config(args.config.as_deref())?;
    if let Some(operators) = args.operators {
        return simulate_population(&args, config, operators);
    }
    let seed = args.seed.unwrap_or(1);
    let summary = excaval::operators::headless::run(config, args.operator, seed)
        .context("running the session")?;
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
    let config = excaval::operators::population::PopulationConfig {
        operators,
        sessions: args.sessions,
        seed: args.seed.unwrap_or(7),
        sim,
        threads: args.threads,
        misjudgement: args.misjudgement,
    };
    let bar = super::progress::bar("simulating", operators * args.sessions);
    let sessions =
        excaval::operators::population::run(&config, &|done, _| bar.set_position(done as u64))
            .context("running the population")?;
    bar.finish_and_clear();
    if let Some(storage) = &storage {
        let stored = excaval::operators::population::store(storage, &sessions, config.seed)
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
    // A failed exercise ranks below every other session.
    let score: Vec<f64> = sessions.iter().map(|s| s.summary.rubric_rank()).collect();
    let failed = sessions
        .iter()
        .filter(|s| s.summary.status == "failed")
        .count();
    println!(
        "experts {experts} of {} ({:.0} %); failed {failed}; Spearman(skill, score) {:.3}",
        sessions.len(),
        100.0 * experts as f64 / sessions.len() as f64,
        excaval::operators::population::spearman(&skill, &score).unwrap_or(f64::NAN)
    );
    Ok(())
}
