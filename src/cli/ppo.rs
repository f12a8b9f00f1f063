//! `excaval ppo`: policies trained in the simulator with the learned score
//! as reward (`train`), and run (`eval`).

use anyhow::Context;
use excaval::ppo::excavator::{ExcavatorConfig, GoalRule, LearnedReward, ObsKind, RewardMode};
use excaval::ppo::run::Start;

use super::choice;

#[derive(clap::Subcommand, Debug)]
pub enum PpoCommand {
    /// Train a policy with PPO; writes log.csv, checkpoint.json and
    /// policy.json into --out.
    Train(TrainArgs),
    /// Run a trained policy's episodes and report the paper's Table 5
    /// columns per episode and on average.
    Eval(EvalArgs),
    /// Reproduce the paper's Table 5: every reward mode × seeds, each
    /// policy evaluated, mean and 95 % interval per column beside the
    /// paper's, learning curves as SVG.
    Table5(super::ppo_runs::Table5Args),
    /// Make the committed dynamic+safety policy: on each seed `task`, then
    /// dynamic+safety begun from it, then resumed as long again; each stage
    /// evaluated, and the final policy with the highest return on its own
    /// reward written to --out (JSON, and ONNX beside it).
    Best(super::ppo_runs::BestArgs),
    /// Clone a scripted operator's driving into a policy (behaviour
    /// cloning), written as a run folder that `train --warm-start` reads.
    Clone(super::ppo_runs::CloneArgs),
    /// The guided procedure: on each seed the expert cloned with the
    /// pacing guide (`--observation ghost`), then `task` and
    /// dynamic+safety fine-tuned from that clone; every policy evaluated,
    /// the report written to --report and the dynamic+safety policy with
    /// the highest return on its own reward to --out (JSON and ONNX).
    Guided(super::ppo_guided::GuidedArgs),
    /// Write a policy file's ONNX export (normalisation inside; inputs
    /// `obs`, outputs `action` and `value`).
    Export(ExportArgs),
}

#[derive(clap::Args, Debug)]
pub struct ExportArgs {
    /// The policy file.
    pub policy: std::path::PathBuf,
    /// The ONNX file to write.
    #[arg(long)]
    pub out: std::path::PathBuf,
}

/// The environment's flags, shared by `train` and `eval`.
#[derive(clap::Args, Debug)]
pub struct EnvArgs {
    /// Observation vector: the paper's 19 (`paper`) or with the goal
    /// relative to the bucket teeth (`goal`, 22).
    #[arg(long, env = "EXCAVAL_PPO_OBSERVATION", default_value = "paper", value_parser = choice::<ObsKind>(ObsKind::NAMES))]
    pub observation: ObsKind,
    /// Form of the learned reward parts: the display calibration continued
    /// on a log scale past its 0 mark (`dense`), the display scores ÷ 100
    /// (`display`, flat at 0 far from the experts) or the paper's 1 − KL
    /// (`kl`).
    #[arg(long, env = "EXCAVAL_PPO_LEARNED", default_value = "dense", value_parser = choice::<LearnedReward>(LearnedReward::NAMES))]
    pub learned: LearnedReward,
    /// Actions per episode before it is truncated (one action per 0.1 s).
    #[arg(long, env = "EXCAVAL_PPO_MAX_STEPS", default_value_t = 1_200)]
    pub max_steps: usize,
    /// The engine-speed dial for the whole run, rpm.
    #[arg(long, env = "EXCAVAL_PPO_ENGINE_SPEED", default_value_t = 1_800.0)]
    pub engine_speed: f64,
    /// Course layout seed (the same course every episode).
    #[arg(long, env = "EXCAVAL_PPO_COURSE_SEED", default_value_t = 1)]
    pub course_seed: u64,
    /// Weights of R_G, R_D and R_S, comma-separated.
    #[arg(
        long,
        env = "EXCAVAL_PPO_WEIGHTS",
        default_value = "1,1,1",
        value_delimiter = ',',
        num_args = 3
    )]
    pub weights: Vec<f64>,
    /// When a goal counts as reached: the paper's `ball` (the teeth within
    /// 1 m of the gate's centre, from any side) or the exercise's `gates`
    /// (the session passes the gate through its corridor, in order).
    #[arg(long, env = "EXCAVAL_PPO_GOAL_RULE", default_value = "ball", value_parser = choice::<GoalRule>(GoalRule::NAMES))]
    pub goal_rule: GoalRule,
    /// Added to R_G on the step a goal is reached (0: the paper's R_G,
    /// which drops as each reached goal moves the target further off).
    #[arg(long, env = "EXCAVAL_PPO_GOAL_BONUS", default_value_t = 0.0)]
    pub goal_bonus: f64,
    /// R_G with the teeth on the goal, in [0, 1]: R_G = C − distance/10
    /// (1: the paper's; 0: a distance cost that pays nothing for lingering).
    #[arg(long, env = "EXCAVAL_PPO_GOAL_OFFSET", default_value_t = 1.0)]
    pub goal_offset: f64,
    /// On completing the course, credit every reward part for each step
    /// left to --max-steps as standing at the last goal would pay (R_G = --goal-offset,
    /// the learned parts held), so finishing early is never worth less
    /// (off: the paper's reward).
    #[arg(long, env = "EXCAVAL_PPO_COMPLETION_CREDIT")]
    pub completion_credit: bool,
    /// Discount per step of the completion credit, in (0, 1]: 1 credits
    /// every step left at full value; PPO's γ (0.99) the discounted return
    /// of the steps the credit replaces (docs/PPO.md, session 17).
    #[arg(long, env = "EXCAVAL_PPO_CREDIT_DISCOUNT", default_value_t = 1.0)]
    pub credit_discount: f64,
    /// Share of training episodes (0–1) that start along the course, at a
    /// moment of the scripted expert's drive of it (one every 5 s), instead
    /// of at its beginning (0: the paper's). Evaluation always starts at
    /// the beginning.
    #[arg(long, env = "EXCAVAL_PPO_START_ALONG", default_value_t = 0.0)]
    pub start_along: f64,
    /// A fifth action that sets the pacing guide's pace, 2^a times the
    /// expert's for a in [−1, 1], never sent to the machine (`--observation
    /// ghost` only): the policy chooses how fast to drive the course.
    #[arg(long, env = "EXCAVAL_PPO_GUIDE_PACE")]
    pub guide_pace: bool,
}

#[derive(clap::Args, Debug)]
pub struct TrainArgs {
    /// Reward: R_G alone or with the learned parts.
    #[arg(long, env = "EXCAVAL_PPO_REWARD", default_value = "task", value_parser = choice::<RewardMode>(RewardMode::NAMES))]
    pub reward: RewardMode,
    /// The run's seed.
    #[arg(long, env = "EXCAVAL_PPO_SEED", default_value_t = 1)]
    pub seed: u64,
    /// Environment steps to train for.
    #[arg(long, env = "EXCAVAL_PPO_STEPS", default_value_t = 1_000_000)]
    pub steps: u64,
    /// Output folder.
    #[arg(long, env = "EXCAVAL_PPO_OUT")]
    pub out: std::path::PathBuf,
    /// Go on from the checkpoint in this run folder (same settings).
    #[arg(long, conflicts_with = "warm_start")]
    pub resume: Option<std::path::PathBuf>,
    /// Begin from the policy of the run in this folder (its actor, log σ
    /// and observation statistics; e.g. a `task` run), with a fresh critic,
    /// optimisers, reward scaling and learning-rate schedule. Its
    /// observation must be this run's.
    #[arg(long)]
    pub warm_start: Option<std::path::PathBuf>,
    #[command(flatten)]
    pub env: EnvArgs,
    /// Environments stepped together.
    #[arg(long, env = "EXCAVAL_PPO_ENVS", default_value_t = 8)]
    pub envs: usize,
    /// Steps per environment per update.
    #[arg(long, env = "EXCAVAL_PPO_ROLLOUT", default_value_t = 256)]
    pub rollout: usize,
    /// Minibatches per epoch.
    #[arg(long, env = "EXCAVAL_PPO_MINIBATCHES", default_value_t = 32)]
    pub minibatches: usize,
    /// Epochs per update.
    #[arg(long, env = "EXCAVAL_PPO_EPOCHS", default_value_t = 10)]
    pub epochs: usize,
    /// Actor learning rate.
    #[arg(long, env = "EXCAVAL_PPO_LR_ACTOR", default_value_t = 3e-4)]
    pub lr_actor: f64,
    /// Critic learning rate.
    #[arg(long, env = "EXCAVAL_PPO_LR_CRITIC", default_value_t = 1e-3)]
    pub lr_critic: f64,
    /// The policy's initial σ in action units (actions span [−1, 1]; 1 is
    /// CleanRL's, 0.5 the paper's code's fixed σ); learnt from there.
    #[arg(long, env = "EXCAVAL_PPO_INIT_STD", default_value_t = 1.0)]
    pub init_std: f64,
    /// Discount per action (CleanRL's 0.99: a horizon of about 100
    /// actions, 10 s; the course takes an expert minutes).
    #[arg(long, env = "EXCAVAL_PPO_GAMMA", default_value_t = 0.99)]
    pub gamma: f64,
    /// Keep σ where the run starts it (--init-std, or a warm start's
    /// source) instead of learning it.
    #[arg(long, env = "EXCAVAL_PPO_FIXED_STD")]
    pub fixed_std: bool,
    /// Updates at the start of the run that fit only the critic (the
    /// policy keeps still): a warm start's fresh critic learns the source
    /// policy's values before the policy moves.
    #[arg(long, env = "EXCAVAL_PPO_CRITIC_WARMUP", default_value_t = 0)]
    pub critic_warmup: usize,
    /// Keep the observation statistics where the run starts them (a warm
    /// start's source's) instead of updating them from the rollouts: they
    /// are part of the policy.
    #[arg(long, env = "EXCAVAL_PPO_FIXED_OBS_NORM")]
    pub fixed_obs_norm: bool,
    /// Stop an update's epochs once an epoch's last minibatch has an
    /// approximate KL above this (CleanRL's `--target-kl`; off by default).
    #[arg(long, env = "EXCAVAL_PPO_TARGET_KL")]
    pub target_kl: Option<f64>,
    /// β of a KL penalty that keeps the policy near the warm start's
    /// source (the loss gains β × the mean KL; 0: none; needs
    /// --warm-start).
    #[arg(long, env = "EXCAVAL_PPO_ANCHOR_KL", default_value_t = 0.0)]
    pub anchor_kl: f64,
    /// Keep only the first N actions near the source (default: all); 4
    /// anchors the setpoints and leaves --guide-pace's pace to the reward.
    #[arg(long, env = "EXCAVAL_PPO_ANCHOR_ACTIONS")]
    pub anchor_actions: Option<usize>,
    /// Threads stepping the environments and running the updates
    /// (default: one per core; the results do not depend on it).
    #[arg(long, env = "EXCAVAL_PPO_THREADS", default_value_t = 0)]
    pub threads: usize,
    /// Checkpoint every this many updates.
    #[arg(long, env = "EXCAVAL_PPO_CHECKPOINT_EVERY", default_value_t = 10)]
    pub checkpoint_every: usize,
    /// Folder of the learned scorer's models (needed by the learned
    /// rewards; with `task`, used to log R_D and R_S when present).
    #[arg(long, env = "EXCAVAL_MODELS", default_value = "models")]
    pub models: std::path::PathBuf,
}

#[derive(clap::Args, Debug)]
pub struct EvalArgs {
    /// The policy file (policy.json of a run folder).
    pub policy: std::path::PathBuf,
    /// Episodes to run.
    #[arg(long, default_value_t = 5)]
    pub episodes: usize,
    /// Act with the policy's mean instead of sampling it (the environment
    /// is deterministic: every episode is then the same).
    #[arg(long)]
    pub mean: bool,
    /// Act uniformly at random instead (a baseline; the policy file still
    /// gives the environment's settings).
    #[arg(long, conflicts_with = "operator")]
    pub random: bool,
    /// Let this scripted operator drive instead (a baseline: `smooth`
    /// drives like the experts; the policy file still gives the
    /// environment's settings and the reward its return is counted in).
    #[arg(long, value_parser = choice::<excaval::operators::Style>(excaval::operators::Style::NAMES))]
    pub operator: Option<excaval::operators::Style>,
    /// The scripted operator's pace, percent of its profile's bucket speed
    /// (100: as it drives; 200: the same hands twice as fast).
    #[arg(long, requires = "operator", value_parser = clap::value_parser!(u32).range(10..=1000))]
    pub operator_pace: Option<u32>,
    /// Seed of episode 0's sampling (episode k: seed + k).
    #[arg(long, default_value_t = 1_000)]
    pub seed: u64,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Also report each episode's discounted return at these discounts
    /// (comma-separated): the value a learner with that γ maximises from
    /// the start, beside the undiscounted parts an evaluation counts.
    #[arg(long, value_delimiter = ',')]
    pub gamma: Vec<f64>,
    /// Count the returns with this completion-credit discount instead of
    /// the policy's own (the drive is the same: nothing observed depends
    /// on the reward's form).
    #[arg(long)]
    pub credit_discount: Option<f64>,
    /// Count the returns with this goal bonus instead of the policy's own
    /// (as --credit-discount).
    #[arg(long)]
    pub goal_bonus: Option<f64>,
    /// Folder of the learned scorer's models (for the learned columns).
    #[arg(long, env = "EXCAVAL_MODELS", default_value = "models")]
    pub models: std::path::PathBuf,
}

pub fn ppo(cmd: PpoCommand) -> anyhow::Result<()> {
    match cmd {
        PpoCommand::Train(a) => train(a),
        PpoCommand::Eval(a) => eval(a),
        PpoCommand::Table5(a) => super::ppo_runs::table5(a),
        PpoCommand::Best(a) => super::ppo_runs::best(a),
        PpoCommand::Clone(a) => super::ppo_runs::clone(a),
        PpoCommand::Guided(a) => super::ppo_guided::guided(a),
        PpoCommand::Export(a) => {
            let file = excaval::ppo::PolicyFile::load(&a.policy)?;
            excaval::ppo::onnx::save_policy_onnx(&file, &a.out)?;
            println!("{}", a.out.display());
            Ok(())
        }
    }
}

/// The scorer when its folder has models; an error when `required`.
pub(super) fn scorer(
    models: &std::path::Path,
    required: bool,
) -> anyhow::Result<Option<(excaval::score::Scorer, String)>> {
    let manifest = models.join("manifest.json");
    if !required && !manifest.exists() {
        return Ok(None);
    }
    let scorer = excaval::score::Scorer::load(models)
        .with_context(|| format!("loading the learned scorer from {}", models.display()))?;
    let bytes =
        std::fs::read(&manifest).with_context(|| format!("reading {}", manifest.display()))?;
    Ok(Some((scorer, excaval::identity::sha256_hex(&bytes))))
}

/// The command-line flags of the reward's options off their defaults (the
/// paper's reward), for a command written into a report.
pub(super) fn reward_flags(e: &ExcavatorConfig) -> String {
    let mut flags = String::new();
    if e.weights != [1.0; 3] {
        let w: Vec<String> = e.weights.iter().map(|w| w.to_string()).collect();
        flags += &format!(" --weights {}", w.join(","));
    }
    if e.goal_rule != GoalRule::Ball {
        flags += &format!(" --goal-rule {}", e.goal_rule.name());
    }
    if e.goal_bonus != 0.0 {
        flags += &format!(" --goal-bonus {}", e.goal_bonus);
    }
    if e.goal_offset != 1.0 {
        flags += &format!(" --goal-offset {}", e.goal_offset);
    }
    if e.completion_credit {
        flags += " --completion-credit";
    }
    if e.credit_discount != 1.0 {
        flags += &format!(" --credit-discount {}", e.credit_discount);
    }
    if e.start_along != 0.0 {
        flags += &format!(" --start-along {}", e.start_along);
    }
    if e.guide_pace {
        flags += " --guide-pace";
    }
    flags
}

pub(super) fn env_config(reward: RewardMode, a: &EnvArgs) -> anyhow::Result<ExcavatorConfig> {
    let weights: [f64; 3] = a
        .weights
        .clone()
        .try_into()
        .map_err(|_| anyhow::anyhow!("--weights takes three numbers"))?;
    let c = ExcavatorConfig {
        reward,
        weights,
        observation: a.observation,
        learned: a.learned,
        max_steps: a.max_steps,
        engine_speed: a.engine_speed,
        course_seed: a.course_seed,
        goal_rule: a.goal_rule,
        goal_bonus: a.goal_bonus,
        goal_offset: a.goal_offset,
        completion_credit: a.completion_credit,
        credit_discount: a.credit_discount,
        start_along: a.start_along,
        guide_pace: a.guide_pace,
        ..ExcavatorConfig::default()
    };
    c.validate()?;
    Ok(c)
}

fn train(a: TrainArgs) -> anyhow::Result<()> {
    let env = env_config(a.reward, &a.env)?;
    let scorer = scorer(&a.models, a.reward.needs_scorer())?;
    let hyper = excaval::ppo::Hyper {
        envs: a.envs,
        rollout: a.rollout,
        minibatches: a.minibatches,
        epochs: a.epochs,
        lr_actor: a.lr_actor,
        lr_critic: a.lr_critic,
        init_std: a.init_std,
        gamma: a.gamma,
        learn_std: !a.fixed_std,
        critic_warmup: a.critic_warmup,
        learn_obs_norm: !a.fixed_obs_norm,
        target_kl: a.target_kl,
        anchor_kl: a.anchor_kl,
        anchor_actions: a.anchor_actions,
        ..Default::default()
    };
    let threads = threads(a.threads);
    let config = excaval::ppo::TrainConfig {
        env,
        hyper,
        seed: a.seed,
        total_steps: a.steps,
        threads,
        out: a.out.clone(),
        checkpoint_every: a.checkpoint_every,
        scorer_fingerprint: scorer.as_ref().map(|(_, f)| f.clone()),
    };
    let start = match (&a.resume, &a.warm_start) {
        (Some(dir), _) => Start::Resume(Box::new(excaval::ppo::run::load_checkpoint(dir)?)),
        (None, Some(dir)) => excaval::ppo::run::warm_start_from(dir)?,
        (None, None) => Start::Fresh,
    };
    let total = excaval::ppo::run::total_updates(&config.hyper, config.total_steps);
    let bar = super::progress::bar("training", total);
    let started = std::time::Instant::now();
    let outcome = excaval::ppo::run(&config, start, scorer.as_ref().map(|(s, _)| s), |l, sps| {
        bar.set_position(l.update as u64);
        let ret = l
            .episodic_return
            .map_or("—".to_string(), |r| format!("{r:.1}"));
        bar.set_message(format!("training: {sps:.0} steps/s, return {ret}"));
    })?;
    bar.finish_and_clear();
    let last = outcome.logs.iter().rev().find_map(|l| l.episodic_return);
    println!(
        "trained {} steps in {:.1} s ({} updates, reward {}, seed {}); last episodic return {}; {}",
        outcome.learner.global_step,
        started.elapsed().as_secs_f64(),
        outcome.learner.updates_done,
        a.reward.name(),
        a.seed,
        last.map_or("—".into(), |r| format!("{r:.2}")),
        a.out.join("policy.json").display()
    );
    Ok(())
}

fn eval(a: EvalArgs) -> anyhow::Result<()> {
    use excaval::ppo::eval::Acting;
    let file = excaval::ppo::PolicyFile::load(&a.policy)?;
    let policy = file.policy()?;
    let mut env = file
        .env_config()
        .with_context(|| format!("{}: the environment settings", a.policy.display()))?;
    if let Some(c) = a.credit_discount {
        env.credit_discount = c;
    }
    if let Some(b) = a.goal_bonus {
        env.goal_bonus = b;
    }
    env.validate()?;
    if let Some(g) = a.gamma.iter().find(|g| !(**g > 0.0 && **g <= 1.0)) {
        anyhow::bail!("--gamma: a discount must be in (0, 1], got {g}");
    }
    let scorer = scorer(&a.models, env.reward.needs_scorer())?;
    let acting = match (a.operator, a.random, a.mean) {
        (Some(style), _, _) => match a.operator_pace {
            Some(percent) if percent != 100 => Acting::ScriptedAtPace(style, percent),
            _ => Acting::Scripted(style),
        },
        (None, true, _) => Acting::Random,
        (None, false, true) => Acting::Mean,
        (None, false, false) => Acting::Sampled,
    };
    let reports = excaval::ppo::eval::episodes(
        Some(&policy),
        &env,
        scorer.as_ref().map(|(s, _)| s),
        acting,
        a.episodes,
        a.seed,
    )?;
    let summary = excaval::ppo::eval::summarise(&reports);
    let discounted: Vec<_> = a
        .gamma
        .iter()
        .map(|&g| {
            let each: Vec<f64> = reports.iter().map(|r| r.discounted_return(g)).collect();
            let mean = each.iter().sum::<f64>() / each.len().max(1) as f64;
            serde_json::json!({"gamma": g, "episodes": each, "mean": mean})
        })
        .collect();
    if a.json {
        let mut v = serde_json::json!({"policy": a.policy, "acting": acting, "episodes": reports, "mean": summary});
        if !discounted.is_empty() {
            v["discounted_returns"] = serde_json::Value::Array(discounted);
        }
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print!("{}", excaval::ppo::eval::markdown(&reports, &summary));
        for d in &discounted {
            println!(
                "discounted return at γ {}: mean {:.1}",
                d["gamma"],
                d["mean"].as_f64().unwrap_or(f64::NAN)
            );
        }
    }
    Ok(())
}

pub(super) fn threads(asked: usize) -> usize {
    match asked {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        n => n,
    }
}
