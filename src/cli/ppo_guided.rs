//! `excaval ppo guided`: the guided procedure (`ppo::guided`): per seed a
//! clone of the expert with the pacing guide, `task` and `dynamic+safety`
//! fine-tuned from it, the report and the kept `dynamic+safety` policy.

use anyhow::Context;
use excaval::ppo::excavator::RewardMode;

use super::ppo::{env_config, reward_flags, scorer, threads};
use super::ppo_runs::{create_parent, write_kept_policy, ManyRunsArgs};

#[derive(clap::Args, Debug)]
pub struct GuidedArgs {
    /// Seeds to run the procedure on (1…N).
    #[arg(long, default_value_t = 5)]
    pub seeds: usize,
    /// Environment steps of each fine-tuning run.
    #[arg(long, default_value_t = 1_000_000)]
    pub steps: u64,
    /// Sampled evaluation episodes per policy (one more by its mean).
    #[arg(long, default_value_t = 5)]
    pub episodes: usize,
    /// The clones' σ, action units: what the fine-tuning explores with.
    #[arg(long, default_value_t = 0.03)]
    pub clone_std: f64,
    /// The clones' σ of the guide's pace action (`--guide-pace` only).
    #[arg(long)]
    pub pace_std: Option<f64>,
    /// Demonstration episodes per clone.
    #[arg(long, default_value_t = 5)]
    pub demonstrations: usize,
    /// PPO's discount in the fine-tuning (0.999: the horizon at which the
    /// learner ranks the expert's drive first, docs/PPO.md).
    #[arg(long, default_value_t = 0.999)]
    pub gamma: f64,
    /// Updates at the start of each fine-tuning run that move only the
    /// critic.
    #[arg(long, default_value_t = 20)]
    pub critic_warmup: usize,
    /// The actor's Adam learning rate in the fine-tuning.
    #[arg(long, default_value_t = 3e-5)]
    pub lr_actor: f64,
    /// Steps per environment per update in the fine-tuning (× `--envs` a
    /// batch; 32 × 512 kept the clone's drive unanchored, docs/PPO.md).
    #[arg(long, default_value_t = 256)]
    pub rollout: usize,
    /// β of the KL penalty to the clone's actor (0: none).
    #[arg(long, default_value_t = 0.009)]
    pub anchor_kl: f64,
    /// Keep only the first N actions near the clone (default: all); 4
    /// anchors the setpoints and leaves --guide-pace's pace to the reward.
    #[arg(long)]
    pub anchor_actions: Option<usize>,
    /// The kept dynamic+safety policy file; its ONNX export goes beside it.
    #[arg(long, default_value = "models/policies/dynamic-safety-guided.json")]
    pub out: std::path::PathBuf,
    /// The Markdown report (its figures also as JSON beside it).
    #[arg(long, default_value = "docs/GUIDED.md")]
    pub report: std::path::PathBuf,
    /// Where the runs' folders go.
    #[arg(long, default_value = "target/guided")]
    pub runs: std::path::PathBuf,
    #[command(flatten)]
    pub many: ManyRunsArgs,
}

/// `--rollout N` where it is not the default (the committed report's
/// command, made before the flag, stays the command that remakes it).
fn rollout_flag(rollout: usize) -> String {
    if rollout == excaval::ppo::Hyper::default().rollout {
        String::new()
    } else {
        format!(" --rollout {rollout}")
    }
}

pub(super) fn guided(a: GuidedArgs) -> anyhow::Result<()> {
    use excaval::ppo::guided;
    let Some((scorer, fingerprint)) = scorer(&a.many.models, true)? else {
        anyhow::bail!("guided needs the learned scorer");
    };
    let started = std::time::Instant::now();
    let config = guided::GuidedConfig {
        env: env_config(RewardMode::DynamicSafety, &a.many.env)?,
        clone: guided::CloneSettings {
            episodes: a.demonstrations.max(1),
            std: a.clone_std,
            pace_std: a.pace_std,
            ..Default::default()
        },
        hyper: excaval::ppo::Hyper {
            envs: a.many.envs,
            rollout: a.rollout,
            gamma: a.gamma,
            critic_warmup: a.critic_warmup,
            lr_actor: a.lr_actor,
            anchor_kl: a.anchor_kl,
            anchor_actions: a.anchor_actions,
            learn_std: false,
            learn_obs_norm: false,
            ..Default::default()
        },
        seeds: a.seeds.max(1),
        steps: a.steps,
        episodes: a.episodes.max(1),
        threads: threads(a.many.threads),
        runs: a.runs.clone(),
        scorer_fingerprint: Some(fingerprint),
    };
    let bar = super::progress::bar("guided", 3 * config.seeds);
    let results = guided::run_guided(&config, &scorer, |done, _| bar.set_position(done as u64))?;
    bar.finish_and_clear();
    let wall = started.elapsed().as_secs_f64();
    let (seed, file) = guided::best_policy(&results)?;
    let onnx = write_kept_policy(&file, &a.out)?;
    create_parent(&a.report)?;
    let e = &config.env;
    let command = format!(
        "excaval ppo guided --seeds {} --steps {} --episodes {} --clone-std {} --demonstrations {} --gamma {} --critic-warmup {} --lr-actor {} --anchor-kl {} --max-steps {} --observation {} --learned {} --engine-speed {} --course-seed {} --envs {} --out {} --report {}",
        config.seeds, a.steps, config.episodes, a.clone_std, a.demonstrations, a.gamma, a.critic_warmup, a.lr_actor, a.anchor_kl,
        e.max_steps, e.observation.name(), e.learned.name(), e.engine_speed, e.course_seed, a.many.envs, a.out.display(), a.report.display(),
    ) + &rollout_flag(a.rollout)
        + &a.pace_std.map_or(String::new(), |s| format!(" --pace-std {s}"))
        + &a.anchor_actions.map_or(String::new(), |n| format!(" --anchor-actions {n}"))
        + &reward_flags(e);
    let md = guided::markdown(&results, &config, &command, wall);
    std::fs::write(&a.report, &md).with_context(|| format!("writing {}", a.report.display()))?;
    std::fs::write(
        a.report.with_extension("json"),
        serde_json::to_string_pretty(&serde_json::json!({
            "command": command,
            "wall_s": wall,
            "scorer_fingerprint": config.scorer_fingerprint,
            "kept_seed": seed,
            "results": results,
        }))?,
    )?;
    print!("{md}");
    eprintln!(
        "kept seed {seed}: {} and {}",
        a.out.display(),
        onnx.display()
    );
    Ok(())
}
