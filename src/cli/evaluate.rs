//! `excaval evaluate`: the learned scorer validated on held-out operators or on a file of real sessions.

use anyhow::Context;

use super::score::read_wide_file;

#[derive(clap::Args, Debug)]
pub struct EvaluateArgs {
    /// Sessions to evaluate (Vortex wide CSV); default: the synthetic
    /// population the models were trained on (40 operators, seed 7, no
    /// misjudgement), regenerated, of which only the test split's
    /// operators count.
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
    /// Folder of the paper's configuration (`make models` trains it: the
    /// paper's features, the prior as reference), evaluated on the same
    /// sessions side by side; skipped when it holds no manifest.
    #[arg(long, env = "EXCAVAL_PAPER_MODELS", default_value = "models/paper")]
    pub paper_models: std::path::PathBuf,
    /// Evaluate the models of `--models` alone.
    #[arg(long)]
    pub no_paper: bool,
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
            let config = excaval::operators::population::PopulationConfig::scorer_training();
            let (operators, seed) = (config.operators, config.seed);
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
    // The paper's configuration on the same sessions, where it is.
    let paper_manifest = args.paper_models.join(excaval::score::MANIFEST);
    let paper = if args.no_paper || !paper_manifest.is_file() {
        if !args.no_paper {
            eprintln!(
                "no {}: the paper's configuration is not evaluated (`make models` trains it)",
                paper_manifest.display()
            );
        }
        None
    } else {
        let scorer = excaval::score::Scorer::load(&args.paper_models)
            .context("loading the paper's configuration")?;
        let eval = excaval::score::evaluate::evaluate(&scorer, &sessions, config)
            .context("evaluating the paper's configuration")?;
        Some((scorer, eval))
    };
    let json = |full: bool| -> anyhow::Result<serde_json::Value> {
        let one = |e: &excaval::score::evaluate::Evaluation,
                   s: &excaval::score::Scorer|
         -> anyhow::Result<serde_json::Value> {
            let mut v = serde_json::to_value(e)?;
            if let Some(o) = v.as_object_mut() {
                if !full {
                    o.remove("per_session");
                }
                o.insert("dynamic_spread".into(), e.dynamic_spread().into());
                o.insert(
                    "dynamic_after_first_minute_spread".into(),
                    e.dynamic_after_first_minute_spread().into(),
                );
                o.insert("model".into(), serde_json::to_value(s.config())?);
            }
            Ok(v)
        };
        let mut v = one(&eval, &scorer)?;
        if let (Some(o), Some((s, e))) = (v.as_object_mut(), &paper) {
            o.insert("paper".into(), one(e, s)?);
        }
        Ok(v)
    };
    let markdown = || {
        let mut md = eval.markdown(&title);
        if let Some((s, e)) = &paper {
            md.push_str(&format!(
                "\n## Side by side with the paper's configuration\n\nOurs: {}.  \nPaper's: {}.\n\n{}\n{}",
                scorer.config().line(),
                s.config().line(),
                excaval::score::evaluate::side_by_side(&eval, e),
                e.markdown(&format!("{title}: the paper's configuration"))
                    .replacen("# ", "### ", 1),
            ));
        }
        md
    };
    if let Some(prefix) = &args.report {
        let json_path = prefix.with_extension("json");
        let md_path = prefix.with_extension("md");
        std::fs::write(&json_path, serde_json::to_string_pretty(&json(true)?)?)
            .with_context(|| format!("writing {}", json_path.display()))?;
        std::fs::write(&md_path, markdown())
            .with_context(|| format!("writing {}", md_path.display()))?;
    }
    if args.json {
        println!("{}", json(false)?);
    } else {
        println!("Models: {}\n", scorer.config().line());
        print!("{}", markdown());
    }
    Ok(())
}
