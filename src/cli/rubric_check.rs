//! `excaval rubric-check`: a Vortex file's per-step score deltas against the
//! rubric replayed over its rows (docs/RUBRIC.md).

use anyhow::Context;

#[derive(clap::Args, Debug)]
pub struct RubricCheckArgs {
    /// The CSV file (it must have the `Current trainee score at that time`
    /// column).
    pub file: std::path::PathBuf,
    /// Its layout (default: detected from the header).
    #[arg(long, value_parser = super::choice::<excaval::vortex::Layout>(excaval::vortex::Layout::NAMES))]
    pub format: Option<excaval::vortex::Layout>,
    /// Print the comparison as JSON (an array, one object per session).
    #[arg(long)]
    pub json: bool,
}

/// Compare and print; an error when a step disagrees that no rule the file
/// cannot judge explains.
pub fn rubric_check(args: RubricCheckArgs) -> anyhow::Result<()> {
    let name = args.file.display().to_string();
    let text = std::fs::read_to_string(&args.file).with_context(|| format!("reading {name}"))?;
    let read = excaval::vortex::read(&text, &name, args.format)?;
    for w in &read.warnings {
        tracing::warn!("{w}");
    }
    let rubric = excaval::Rubric::arc_swipe();
    let checks = excaval::vortex::rubric_check::check_sessions(&read.sessions, &rubric);
    if checks.is_empty() {
        anyhow::bail!("{name}: no session has the score column, nothing to compare");
    }
    if args.json {
        println!("{}", serde_json::to_string(&checks)?);
    } else {
        println!("session  steps agreeing/total  file total  recomputed  unexplained (steps, points, rule)");
        for c in &checks {
            let mut rules: Vec<&str> = c
                .unexplained
                .iter()
                .flat_map(|u| u.rules.iter().map(String::as_str))
                .collect();
            rules.sort_unstable();
            rules.dedup();
            println!(
                "{}  {}/{}  {:.0}  {:.0}  {}, {:.0}, {}",
                c.session,
                c.agreeing,
                c.steps,
                c.file_total,
                c.recomputed,
                c.unexplained.len(),
                c.unexplained_points(),
                if rules.is_empty() {
                    "—".to_string()
                } else {
                    rules.join(" | ")
                }
            );
            for m in c.unexplained.iter().chain(&c.mismatches) {
                let kind = if m.rules.is_empty() {
                    "MISMATCH"
                } else {
                    "unexplained"
                };
                println!(
                    "    {kind} at time step {}: file {:.0}, rubric {:.0}",
                    m.time, m.file, m.rubric
                );
            }
        }
    }
    let (steps, agreeing): (usize, usize) = checks
        .iter()
        .fold((0, 0), |(s, a), c| (s + c.steps, a + c.agreeing));
    let mismatches: usize = checks.iter().map(|c| c.mismatches.len()).sum();
    let unexplained: usize = checks.iter().map(|c| c.unexplained.len()).sum();
    let points = checks.iter().map(|c| c.unexplained_points()).sum::<f64>() + 0.0;
    eprintln!(
        "{agreeing} of {steps} steps agree; {unexplained} steps ({points:.0} points) only rules the file cannot judge explain; {mismatches} mismatches"
    );
    if mismatches > 0 {
        anyhow::bail!("{mismatches} steps disagree with the rubric");
    }
    Ok(())
}
