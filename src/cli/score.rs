//! `excaval score`: the learned scores of the sessions of a Vortex wide file.

use anyhow::Context;

#[derive(clap::Args, Debug)]
pub struct ScoreArgs {
    /// The CSV file (Vortex wide layout).
    pub file: std::path::PathBuf,
    #[command(flatten)]
    pub model: super::ModelArgs,
    /// Print a JSON array, one object per session (each naming the model
    /// configuration in `model`).
    #[arg(long)]
    pub json: bool,
}

pub fn score(args: ScoreArgs) -> anyhow::Result<()> {
    let scorer = excaval::score::Scorer::load_with(&args.model.models, args.model.reference)
        .context("loading the learned scorer")?;
    let read = read_wide_file(&args.file)?;
    let out = excaval::vortex::scoring::score_sessions(&scorer, &read.sessions)
        .context("scoring the sessions")?;
    let model = scorer.config().line();
    if args.json {
        let rows: Vec<serde_json::Value> = out
            .iter()
            .map(|s| {
                let mut v = serde_json::to_value(s)?;
                if let Some(o) = v.as_object_mut() {
                    o.insert("model".into(), model.clone().into());
                }
                Ok(v)
            })
            .collect::<Result<_, serde_json::Error>>()?;
        println!("{}", serde_json::to_string(&rows)?);
        return Ok(());
    }
    println!("models: {model}");
    for s in &out {
        println!(
            "{}  dynamic {:5.1}  safety {:5.1}  learned {:5.1}  rubric {:4.0}  ({} points)",
            s.session, s.dynamic, s.safety, s.learned, s.rubric, s.points
        );
    }
    Ok(())
}

pub(crate) fn read_wide_file(path: &std::path::Path) -> anyhow::Result<excaval::vortex::ReadFile> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {name}"))?;
    let read = excaval::vortex::read(&text, &name, Some(excaval::vortex::Layout::Wide))?;
    for w in &read.warnings {
        tracing::warn!("{w}");
    }
    Ok(read)
}
