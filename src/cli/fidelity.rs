//! `excaval fidelity`: a synthetic population side by side with the real
//! sessions of a Vortex file (issue #13 §4), as a table, JSON or a Markdown
//! report with SVG plots.

use anyhow::Context;

use excaval::fidelity::report::{self, Provenance};
use excaval::operators::population::PopulationConfig;

/// Where `--report` without a path writes.
const DEFAULT_REPORT: &str = "docs/FIDELITY.md";

#[derive(clap::Args, Debug)]
pub struct FidelityArgs {
    /// The real sessions: a Vortex file (wide layout, or long; detected
    /// from the header) with the engine columns (`Engine RPM (%)`, `Engine
    /// Torque`, `Current Engine Power`) and the idle time.
    #[arg(long, env = "EXCAVAL_FIDELITY_REAL")]
    pub real: std::path::PathBuf,
    /// Synthetic operators to draw (default: the population's default, 40).
    #[arg(long, env = "EXCAVAL_OPERATORS")]
    pub operators: Option<usize>,
    /// Sessions per synthetic operator (default: the population's default).
    #[arg(long, env = "EXCAVAL_SESSIONS")]
    pub sessions: Option<usize>,
    /// Seed of the synthetic population (default: the population's
    /// default, 7).
    #[arg(long, env = "EXCAVAL_SEED")]
    pub seed: Option<u64>,
    /// Scale of the synthetic operators' arc-radius misjudgement: 1 as
    /// the skill profiles define it (0.15 of the radius at the novice end;
    /// the default), 0 none (the population `make models` trains the
    /// committed models on).
    #[arg(long, env = "EXCAVAL_MISJUDGEMENT", default_value_t = excaval::operators::population::PopulationConfig::default().misjudgement)]
    pub misjudgement: f64,
    /// Worker threads for the population (default: one per core).
    #[arg(long, env = "EXCAVAL_THREADS", default_value_t = 0)]
    pub threads: usize,
    /// Simulator configuration as a JSON file (as `simulate --config`).
    #[arg(long, env = "EXCAVAL_SIM_CONFIG")]
    pub config: Option<std::path::PathBuf>,
    /// Draws of the faithful-population reference: how the same figures
    /// come out when the real side is itself drawn from the synthetic
    /// population (one held-out operator per real session), seeded by
    /// the population seed; 0 leaves it out.
    #[arg(long, env = "EXCAVAL_FIDELITY_NULL_DRAWS", default_value_t = 1000)]
    pub null_draws: usize,
    /// Print the comparison as one JSON object instead of a table.
    #[arg(long, env = "EXCAVAL_JSON")]
    pub json: bool,
    /// Also write the Markdown report here (default docs/FIDELITY.md when
    /// given without a path), with its SVG plots in a folder beside it
    /// named after it (docs/fidelity/).
    #[arg(long, env = "EXCAVAL_FIDELITY_REPORT", num_args = 0..=1, default_missing_value = DEFAULT_REPORT)]
    pub report: Option<std::path::PathBuf>,
}

pub fn fidelity(args: FidelityArgs) -> anyhow::Result<()> {
    let sim = super::simulate::load_config(args.config.as_deref())?;
    let name = args.real.display().to_string();
    let text = std::fs::read_to_string(&args.real).with_context(|| format!("reading {name}"))?;
    let read = excaval::vortex::read(&text, &name, None)?;
    for w in &read.warnings {
        tracing::warn!("{w}");
    }
    let real = excaval::fidelity::real_sessions(&read.sessions, &name)?;

    let defaults = PopulationConfig::default();
    let config = PopulationConfig {
        operators: args.operators.unwrap_or(defaults.operators),
        sessions: args.sessions.unwrap_or(defaults.sessions),
        seed: args.seed.unwrap_or(defaults.seed),
        sim,
        threads: args.threads,
        misjudgement: args.misjudgement,
    };
    anyhow::ensure!(config.operators > 0, "--operators must be at least 1");
    anyhow::ensure!(config.sessions > 0, "--sessions must be at least 1");
    let bar = super::progress::bar("simulating", config.operators * config.sessions);
    let population =
        excaval::operators::population::run(&config, &|done, _| bar.set_position(done as u64))
            .context("running the population")?;
    bar.finish_and_clear();
    let synthetic = excaval::fidelity::synthetic_sessions(&population, config.seed)?;
    let mut comparison = excaval::fidelity::compare(&real, &synthetic)?;
    if args.null_draws > 0 {
        let groups: Vec<usize> = population.iter().map(|s| s.operator_index).collect();
        let config = excaval::fidelity::null::NullConfig {
            draws: args.null_draws,
            seed: config.seed,
        };
        comparison.null = Some(
            excaval::fidelity::null::null_reference(&comparison, &synthetic, &groups, config)
                .context("the faithful-population reference")?,
        );
    }

    if let Some(path) = &args.report {
        let provenance = Provenance {
            real_file: name.clone(),
            operators: config.operators,
            sessions: config.sessions,
            seed: config.seed,
            command: command_line(&name, &config, args.null_draws, path),
        };
        let rendered = report::render(&comparison, &provenance, &report::plot_dir(path));
        let written = rendered.write(path)?;
        eprintln!(
            "wrote {} and {} plots",
            path.display(),
            written.len().saturating_sub(1)
        );
    }
    if args.json {
        println!("{}", serde_json::to_string(&comparison)?);
    } else {
        print!("{}", comparison.table());
    }
    Ok(())
}

/// The command that regenerates this report, for its header.
fn command_line(
    real: &str,
    c: &PopulationConfig,
    null_draws: usize,
    report: &std::path::Path,
) -> String {
    // Every population parameter named, so the header regenerates the
    // report whatever the defaults become.
    format!(
        "excaval fidelity --real {real} --operators {} --sessions {} --seed {} --misjudgement {} --null-draws {null_draws} --report {}",
        c.operators,
        c.sessions,
        c.seed,
        c.misjudgement,
        report.display()
    )
}
