//! `excaval ppo table5|best|clone`: the commands that make many runs or a
//! run's source (Table 5, the committed policy's procedure, a clone of a
//! scripted operator).

use anyhow::Context;
use excaval::ppo::excavator::RewardMode;

use super::choice;
use super::ppo::{env_config, reward_flags, scorer, threads, EnvArgs};

#[derive(clap::Args, Debug)]
pub struct Table5Args {
    /// Seeds per reward mode.
    #[arg(long, default_value_t = 5)]
    pub seeds: usize,
    /// Environment steps per policy.
    #[arg(long, default_value_t = 200_000)]
    pub steps: u64,
    /// Sampled evaluation episodes per policy.
    #[arg(long, default_value_t = 5)]
    pub episodes: usize,
    /// The Markdown report; the plot goes beside it, in a folder named
    /// after it (docs/TABLE5.md → docs/table5/curves.svg).
    #[arg(long, default_value = "docs/TABLE5.md")]
    pub out: std::path::PathBuf,
    /// Where the runs' folders go.
    #[arg(long, default_value = "target/table5")]
    pub runs: std::path::PathBuf,
    #[command(flatten)]
    pub many: ManyRunsArgs,
}

/// The flags of a command that trains many runs (`table5`, `best`).
#[derive(clap::Args, Debug)]
pub struct ManyRunsArgs {
    #[command(flatten)]
    pub env: EnvArgs,
    /// Environments stepped together per run.
    #[arg(long, default_value_t = 8)]
    pub envs: usize,
    /// Threads stepping the environments (default: one per core; the
    /// results do not depend on it).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Folder of the learned scorer's models.
    #[arg(long, env = "EXCAVAL_MODELS", default_value = "models")]
    pub models: std::path::PathBuf,
}

#[derive(clap::Args, Debug)]
pub struct BestArgs {
    /// Seeds to run the procedure on (1…N).
    #[arg(long, default_value_t = 5)]
    pub seeds: usize,
    /// Environment steps of each stage (the resumed stage ends at twice
    /// this).
    #[arg(long, default_value_t = 1_000_000)]
    pub steps: u64,
    /// Sampled evaluation episodes per stage.
    #[arg(long, default_value_t = 5)]
    pub episodes: usize,
    /// The kept policy file; its ONNX export goes beside it (.onnx).
    #[arg(long, default_value = "models/policies/dynamic-safety.json")]
    pub out: std::path::PathBuf,
    /// Where the runs' folders go.
    #[arg(long, default_value = "target/best")]
    pub runs: std::path::PathBuf,
    /// Print the seeds' results as JSON instead of the table.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub many: ManyRunsArgs,
}

#[derive(clap::Args, Debug)]
pub struct CloneArgs {
    /// The scripted operator cloned.
    #[arg(long, default_value = "smooth", value_parser = choice::<excaval::operators::Style>(excaval::operators::Style::NAMES))]
    pub operator: excaval::operators::Style,
    /// Demonstration episodes: the first as the operator drives it, the
    /// rest with noise on the executed actions (the labels stay its own).
    #[arg(long, default_value_t = 5)]
    pub demonstrations: usize,
    /// σ of that noise, action units.
    #[arg(long, default_value_t = 0.2)]
    pub action_noise: f64,
    /// Passes over the demonstrations.
    #[arg(long, default_value_t = 300)]
    pub epochs: usize,
    /// Demonstration pairs per Adam step.
    #[arg(long, default_value_t = 256)]
    pub minibatch: usize,
    /// Adam's learning rate.
    #[arg(long, default_value_t = 1e-3)]
    pub lr: f64,
    /// The clone's σ (action units): what a warm start from it explores
    /// with (it keeps the source's σ).
    #[arg(long, default_value_t = 0.1)]
    pub std: f64,
    /// The σ of the guide's pace action instead (`--guide-pace` only): how
    /// widely a warm start from the clone tries other paces.
    #[arg(long)]
    pub pace_std: Option<f64>,
    /// Seed of the networks, the noise and the minibatch order.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The run folder written.
    #[arg(long)]
    pub out: std::path::PathBuf,
    #[command(flatten)]
    pub env: EnvArgs,
}

pub(super) fn table5(a: Table5Args) -> anyhow::Result<()> {
    use excaval::ppo::table5;
    let Some((scorer, fingerprint)) = scorer(&a.many.models, true)? else {
        anyhow::bail!("table5 needs the learned scorer");
    };
    let config = table5::Table5Config {
        modes: table5::MODES.to_vec(),
        seeds: a.seeds.max(1),
        steps: a.steps,
        episodes: a.episodes.max(1),
        env: env_config(RewardMode::Task, &a.many.env)?,
        hyper: excaval::ppo::Hyper {
            envs: a.many.envs,
            ..Default::default()
        },
        threads: threads(a.many.threads),
        runs: a.runs.clone(),
        scorer_fingerprint: Some(fingerprint),
    };
    let started = std::time::Instant::now();
    let total = config.modes.len() * config.seeds;
    let bar = super::progress::bar("table 5", total);
    let results = table5::run_table5(&config, &scorer, |done, _| bar.set_position(done as u64))?;
    bar.finish_and_clear();
    let wall = started.elapsed().as_secs_f64();
    let stem = a
        .out
        .file_stem()
        .map(|s| s.to_string_lossy().to_lowercase())
        .unwrap_or_else(|| "table5".into());
    let dir = a
        .out
        .parent()
        .unwrap_or(std::path::Path::new("."))
        .join(&stem);
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    std::fs::write(dir.join("curves.svg"), table5::curves_svg(&results))?;
    let e = &config.env;
    let command = format!(
        "excaval ppo table5 --seeds {} --steps {} --episodes {} --max-steps {} --observation {} --learned {} --engine-speed {} --course-seed {} --envs {} --out {}",
        config.seeds,
        config.steps,
        config.episodes,
        e.max_steps,
        e.observation.name(),
        e.learned.name(),
        e.engine_speed,
        e.course_seed,
        config.hyper.envs,
        a.out.display()
    ) + &reward_flags(e);
    let md = table5::markdown(
        &results,
        &config,
        &command,
        wall,
        &format!("{stem}/curves.svg"),
    );
    std::fs::write(&a.out, &md).with_context(|| format!("writing {}", a.out.display()))?;
    std::fs::write(
        a.out.with_extension("json"),
        serde_json::to_string_pretty(&serde_json::json!({
            "command": command,
            "wall_s": wall,
            "scorer_fingerprint": config.scorer_fingerprint,
            "results": results,
        }))?,
    )?;
    print!("{md}");
    Ok(())
}

pub(super) fn best(a: BestArgs) -> anyhow::Result<()> {
    use excaval::ppo::procedure;
    let Some((scorer, fingerprint)) = scorer(&a.many.models, true)? else {
        anyhow::bail!("best needs the learned scorer");
    };
    let config = procedure::ProcedureConfig {
        env: env_config(RewardMode::DynamicSafety, &a.many.env)?,
        hyper: excaval::ppo::Hyper {
            envs: a.many.envs,
            ..Default::default()
        },
        seeds: a.seeds.max(1),
        steps: a.steps,
        episodes: a.episodes.max(1),
        threads: threads(a.many.threads),
        runs: a.runs.clone(),
        scorer_fingerprint: Some(fingerprint),
    };
    let bar = super::progress::bar("procedure", 3 * config.seeds);
    let results =
        procedure::run_procedure(&config, &scorer, |done, _| bar.set_position(done as u64))?;
    bar.finish_and_clear();
    let (seed, file) = procedure::best_policy(&results)?;
    let onnx = write_kept_policy(&file, &a.out)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&results)?);
    } else {
        print!("{}", procedure::markdown(&results));
    }
    eprintln!(
        "kept seed {seed}: {} and {}",
        a.out.display(),
        onnx.display()
    );
    Ok(())
}

/// Create the folder `path` goes in, if it has one.
pub(super) fn create_parent(path: &std::path::Path) -> anyhow::Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    Ok(())
}

/// Write a procedure's kept policy to `out` and its ONNX export beside it
/// (`.onnx`); returns the ONNX file's path.
pub(super) fn write_kept_policy(
    file: &excaval::ppo::PolicyFile,
    out: &std::path::Path,
) -> anyhow::Result<std::path::PathBuf> {
    create_parent(out)?;
    file.save(out)?;
    let onnx = out.with_extension("onnx");
    excaval::ppo::onnx::save_policy_onnx(file, &onnx)?;
    Ok(onnx)
}

pub(super) fn clone(a: CloneArgs) -> anyhow::Result<()> {
    let config = excaval::ppo::clone::CloneConfig {
        env: env_config(RewardMode::Task, &a.env)?,
        operator: a.operator,
        fit: excaval::ppo::clone::CloneSettings {
            episodes: a.demonstrations,
            action_noise: a.action_noise,
            epochs: a.epochs,
            minibatch: a.minibatch,
            lr: a.lr,
            std: a.std,
            pace_std: a.pace_std,
        },
        hyper: excaval::ppo::Hyper::default(),
        seed: a.seed,
        out: a.out.clone(),
    };
    let outcome = excaval::ppo::clone::clone_operator(&config)?;
    println!(
        "cloned the {:?} operator: {} pairs, {} epochs, loss {}; {}",
        a.operator,
        outcome.pairs,
        a.epochs,
        outcome
            .losses
            .last()
            .map_or("—".into(), |l| format!("{l:.5}")),
        a.out.join("policy.json").display()
    );
    Ok(())
}
