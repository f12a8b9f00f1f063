//! `excaval export`: stored sessions in the Vortex wide layout.

use anyhow::Context;

#[derive(clap::Args, Debug)]
#[command(group(clap::ArgGroup::new("which").required(true).args(["session", "all"])))]
pub struct ExportArgs {
    /// Export this session (repeatable).
    #[arg(long)]
    pub session: Vec<String>,
    /// Export every stored session.
    #[arg(long)]
    pub all: bool,
    /// Output CSV file.
    #[arg(long)]
    pub out: std::path::PathBuf,
    #[command(flatten)]
    pub store: super::DbArg,
}

pub fn export(args: ExportArgs) -> anyhow::Result<()> {
    let storage =
        excaval::storage::Storage::open(&args.store.db).context("opening the database")?;
    let ids = if args.all {
        storage.session_ids()?
    } else {
        args.session.clone()
    };
    let mut sessions = Vec::with_capacity(ids.len());
    for id in &ids {
        let s = excaval::vortex::export_session(&storage, id)?
            .with_context(|| format!("no session {id} in {}", args.store.db.display()))?;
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
