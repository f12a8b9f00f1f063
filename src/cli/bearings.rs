//! `excaval bearings`: the real course's layout as a Vortex file shows it,
//! the arm's bearing at every goal read from the track ground pressures
//! (`excaval::vortex::bearing`; docs/SIMULATOR.md, "The real course's
//! bearings").

use anyhow::Context;

#[derive(clap::Args, Debug)]
pub struct BearingsArgs {
    /// The Vortex file (wide or long layout; detected from the header)
    /// with the four `Tracks Ground Pressure` columns, `Bucket Height` and
    /// `Engine RPM (%)`.
    #[arg(long, env = "EXCAVAL_BEARINGS_REAL")]
    pub real: Option<std::path::PathBuf>,
    /// Read our own course instead of a file: the smooth operator's
    /// sessions on course seeds 1…`--seeds`, recorded with the track
    /// pressures our machine's pose gives (`sim::track_load`), read by the
    /// same code. Give this or `--real`, not both.
    #[arg(long, env = "EXCAVAL_BEARINGS_SIMULATE")]
    pub simulate: bool,
    /// With `--simulate`: how many course seeds (1, 2, …); unused with
    /// `--real`.
    #[arg(long, env = "EXCAVAL_BEARINGS_SEEDS", default_value_t = 5,
          value_parser = clap::value_parser!(u64).range(1..=1000))]
    pub seeds: u64,
    /// With `--simulate`: the simulator configuration as a JSON file (as
    /// `simulate --config`; docs/SIMULATOR.md, Configuration); unused with
    /// `--real`.
    #[arg(long, env = "EXCAVAL_SIM_CONFIG")]
    pub config: Option<std::path::PathBuf>,
    /// Print the reading as JSON (bearings in rad) instead of a table
    /// (degrees).
    #[arg(long, env = "EXCAVAL_JSON")]
    pub json: bool,
}

/// Our own sessions' course: the configuration and the seeds they ran.
type Ours = Option<(excaval::SimConfig, Vec<u64>)>;

/// The sessions to read: the file's, or our own recorded ones (with what
/// they ran); and a name for messages.
fn sessions(
    args: &BearingsArgs,
) -> anyhow::Result<(Vec<excaval::vortex::VortexSession>, String, Ours)> {
    match (&args.real, args.simulate) {
        (Some(_), true) => anyhow::bail!("give --real FILE or --simulate, not both"),
        (None, false) => {
            anyhow::bail!("give --real FILE (a Vortex file to read) or --simulate (our own course)")
        }
        _ => {}
    }
    if let Some(path) = &args.real {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path).with_context(|| format!("reading {name}"))?;
        let read = excaval::vortex::read(&text, &name, None)?;
        for w in &read.warnings {
            tracing::warn!("{w}");
        }
        return Ok((read.sessions, name, None));
    }
    let config = super::simulate::load_config(args.config.as_deref())?;
    let seeds: Vec<u64> = (1..=args.seeds).collect();
    let sessions = excaval::fidelity::bearings::recorded_sessions(
        &config,
        &seeds,
        excaval::operators::Style::Smooth,
    )
    .context("recording the smooth operator's sessions")?;
    Ok((
        sessions,
        "our course (smooth operator)".to_string(),
        Some((config, seeds)),
    ))
}

/// Read and print.
pub fn bearings(args: BearingsArgs) -> anyhow::Result<()> {
    let (sessions, name, ours) = sessions(&args)?;
    let reading = excaval::vortex::bearing::read_course(&sessions).with_context(|| {
        format!(
            "{name}: no course to read (it needs the four track ground pressures, the bucket \
             height and the engine speed, with the bucket up in at least 8 samples whose load \
             shifts lie round an ellipse: the arm must swing well round the machine)"
        )
    })?;
    if args.json {
        println!("{}", serde_json::to_string(&reading)?);
        return Ok(());
    }
    let e = reading.ellipse;
    println!(
        "load-shift ellipse: centre {:+.3} front–rear, {:+.3} left–right; semi-axes {:.3}, {:.3}",
        e.centre[0], e.centre[1], e.semi[0], e.semi[1]
    );
    println!(
        "bearings, degrees (0 ahead, + to the left); goal 1 is the start, once the bucket is up"
    );
    let deg =
        |b: Option<f64>| b.map_or("    —".to_string(), |b| format!("{:5.0}", b.to_degrees()));
    let count = reading.goals.len().max(
        reading
            .sessions
            .iter()
            .map(|s| s.goals.len())
            .max()
            .unwrap_or(0),
    );
    let header: Vec<String> = (1..=count).map(|v| format!("{v:>5}")).collect();
    println!("{:<26}{}  end", "session", header.join(""));
    for s in &reading.sessions {
        let cells: Vec<String> = s.goals.iter().map(|b| deg(*b)).collect();
        println!("{:<26}{}  {}", s.session, cells.join(""), deg(s.end));
    }
    let cells: Vec<String> = reading.goals.iter().map(|b| deg(*b)).collect();
    println!(
        "{:<26}{}  {}",
        "median (completed)",
        cells.join(""),
        deg(reading.end)
    );
    let strength = |k: Option<f64>| k.map_or("    —".to_string(), |k| format!("{k:5.2}"));
    let cells: Vec<String> = reading.strengths.iter().map(|k| strength(*k)).collect();
    println!(
        "{:<26}{}  {}  (the shift's strength, semi-axes: the arm's moment)",
        "median strength",
        cells.join(""),
        strength(reading.end_strength)
    );
    let mut points: Vec<Option<f64>> = reading.goals.clone();
    points.push(reading.end);
    let swings: Vec<String> = points
        .windows(2)
        .map(|w| match (w[0], w[1]) {
            (Some(a), Some(b)) => format!("{:5.0}", (b - a).to_degrees()),
            _ => "    —".to_string(),
        })
        .collect();
    println!(
        "{:<26}     {}  (goal to goal, then to the end)",
        "median swing",
        swings.join("")
    );
    if let Some((config, seeds)) = ours {
        // Our gates are known: how far the reader is from them.
        let errors = excaval::fidelity::bearings::reader_errors(&config, &seeds, &reading)?;
        if let Some(max) = errors.last() {
            println!(
                "reader vs our gates as laid: {} gates read, |read − laid| median {:.3} rad, \
                 90th percentile {:.3}, max {:.3}",
                errors.len(),
                errors[errors.len() / 2],
                errors[errors.len() * 9 / 10],
                max
            );
        }
    }
    Ok(())
}
