//! `excaval evaluate`: the learned scorer validated on held-out operators or on a file of real sessions.

use anyhow::Context;

use super::score::{read_wide_file, MODEL_POPULATION};

#[derive(clap::Args, Debug)]
pub struct EvaluateArgs {
    /// Sessions to evaluate (Vortex wide CSV); default: the synthetic
    /// population the models were trained on (40 operators, seed 7),
    /// regenerated, of which only the test split's operators count.
    #[arg(long)]
    pub data: Option<std::path::PathBuf>,
    #[command(flatten)]
    pub model: super::ModelArgs,
    /// Also write the report to PREFIX.json and PREFIX.md.
    #[arg(long)]
    pub report: Option<std::path::PathBuf>,
    /// Print the figures as one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Seed of the bootstrap intervals (95 %, over operators).
    #[arg(long, env = "EXCAVAL_BOOTSTRAP_SEED", default_value_t = 7)]
    pub bootstrap_seed: u64,
}

pub fn evaluate(args: EvaluateArgs) -> anyhow::Result<()> {
    use excaval::score::evaluate::LabelledSession;
    let scorer = excaval::score::Scorer::load_with(&args.model.models, args.model.reference)
        .context("loading the learned scorer")?;
    let (sessions, title) = match &args.data {
        Some(path) => {
            let read = read_wide_file(path)?;
            let rubric = excaval::Rubric::arc_swipe();
            let sessions: Vec<LabelledSession> = read
                .sessions
                .iter()
                .zip(excaval::vortex::completed(&read.sessions))
                .map(|(s, done)| excaval::vortex::scoring::labelled(s, &rubric, done))
                .collect();
            (sessions, format!("Evaluation on {}", path.display()))
        }
        None => {
            let (operators, seed) = MODEL_POPULATION;
            let config = excaval::operators::population::PopulationConfig {
                operators,
                seed,
                ..Default::default()
            };
            let bar = super::progress::bar("simulating", operators);
            let pop = excaval::operators::population::run(&config, &|done, _| {
                bar.set_position(done as u64)
            })
            .context("running the population")?;
            bar.finish_and_clear();
            let sessions = pop
                .iter()
                .map(|s| excaval::operators::population::labelled(s, seed))
                .collect();
            (
                sessions,
                format!(
                    "Evaluation on the synthetic population ({operators} operators, seed {seed})"
                ),
            )
        }
    };
    let config = excaval::score::evaluate::EvaluateConfig {
        seed: args.bootstrap_seed,
        ..Default::default()
    };
    let eval =
        excaval::score::evaluate::evaluate(&scorer, &sessions, config).context("evaluating")?;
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
            o.insert("model".into(), serde_json::to_value(scorer.config())?);
        }
        println!("{v}");
    } else {
        println!("Models: {}\n", scorer.config().line());
        print!("{}", eval.markdown(&title));
    }
    Ok(())
}
