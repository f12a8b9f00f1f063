//! `excaval import`: Vortex files into the database, with the rubric recomputed.

use anyhow::Context;

#[derive(clap::Args, Debug)]
pub struct ImportArgs {
    /// The CSV file.
    pub file: std::path::PathBuf,
    /// Its layout (default: detected from the header).
    #[arg(long, value_parser = super::choice::<excaval::vortex::Layout>(excaval::vortex::Layout::NAMES))]
    pub format: Option<excaval::vortex::Layout>,
    #[command(flatten)]
    pub store: super::DbArg,
    /// Print the report as JSON (an array, one object per session).
    #[arg(long)]
    pub json: bool,
}

pub fn import(args: ImportArgs) -> anyhow::Result<()> {
    let name = args.file.display().to_string();
    let text = std::fs::read_to_string(&args.file).with_context(|| format!("reading {name}"))?;
    let read = excaval::vortex::read(&text, &name, args.format)?;
    for w in &read.warnings {
        tracing::warn!("{w}");
    }
    let storage =
        excaval::storage::Storage::open(&args.store.db).context("opening the database")?;
    let report = excaval::vortex::store_imported(
        &storage,
        &read.sessions,
        &name,
        &excaval::Rubric::arc_swipe(),
    )
    .context("storing the sessions (nothing was stored)")?;
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
        return Ok(());
    }
    for s in &report {
        let file = s.file_score.map_or("—".to_string(), |f| format!("{f:.0}"));
        let verdict = if s.disagrees() { "DISAGREES" } else { "agrees" };
        println!(
            "{}  rows {}  events {}  file score {file}  recomputed {:.0}  {verdict}",
            s.id, s.rows, s.events, s.recomputed
        );
        if s.existing_trainee {
            println!(
                "    added to the stored trainee {} (their stored name is kept)",
                s.trainee
            );
        }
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
        args.store.db.display()
    );
    Ok(())
}
