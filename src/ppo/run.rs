//! A training run as `excaval ppo train` makes it: excavator environments
//! stepped in parallel, the PPO learner, and what lands in the output
//! folder — `log.csv` (one line per update), `checkpoint.json` (the
//! learner's whole state, to `--resume`), `policy.json` (the policy file)
//! and `policy.onnx` (the same policy, normalisation inside).

use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::checkpoint::{BegunFrom, PolicyFile};
use super::env::{Env, VecEnv};
use super::excavator::{ExcavatorConfig, ExcavatorEnv};
use super::train::{Hyper, Learner, UpdateLog};
use super::PpoError;
use crate::score::Scorer;

/// One run's settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    /// The environment.
    pub env: ExcavatorConfig,
    /// PPO's hyperparameters.
    pub hyper: Hyper,
    /// The run's seed (networks, sampling, minibatch order).
    pub seed: u64,
    /// Environment steps to train for (rounded up to whole updates).
    pub total_steps: u64,
    /// Threads stepping the environments (results do not depend on it).
    #[serde(skip)]
    pub threads: usize,
    /// Output folder.
    #[serde(skip)]
    pub out: PathBuf,
    /// Write a checkpoint every this many updates (and at the end).
    pub checkpoint_every: usize,
    /// SHA-256 of the scorer's manifest.json, when a scorer is used.
    pub scorer_fingerprint: Option<String>,
}

/// `checkpoint.json`: everything needed to go on training.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Checkpoint {
    /// The run's settings.
    pub config: TrainConfig,
    /// The learner.
    pub learner: Learner,
    /// The run the learner was begun from (`--warm-start`); none from
    /// scratch. Kept across `--resume`.
    #[serde(default)]
    pub begun_from: Option<BegunFrom>,
}

/// What a finished run returns.
#[derive(Debug, Clone)]
pub struct TrainOutcome {
    /// Every update's log line of this invocation.
    pub logs: Vec<UpdateLog>,
    /// The final learner.
    pub learner: Learner,
}

/// The CSV header of `log.csv`.
pub fn csv_header(parts: &[&str]) -> String {
    let mut h = vec![
        "update",
        "global_step",
        "episodes",
        "episodic_return",
        "episodic_length",
    ]
    .into_iter()
    .map(String::from)
    .collect::<Vec<_>>();
    h.extend(parts.iter().map(|p| format!("return_{p}")));
    h.extend(
        [
            "lr_actor",
            "loss",
            "policy_loss",
            "value_loss",
            "entropy",
            "approx_kl",
            "clip_frac",
            "explained_variance",
            "steps_per_s",
        ]
        .map(String::from),
    );
    h.join(",")
}

/// One `log.csv` line.
pub fn csv_line(l: &UpdateLog, steps_per_s: f64) -> String {
    let opt = |v: Option<f64>| v.map_or(String::new(), |x| format!("{x}"));
    let mut f = vec![
        l.update.to_string(),
        l.global_step.to_string(),
        l.episodes.to_string(),
        opt(l.episodic_return),
        opt(l.episodic_length),
    ];
    f.extend(l.parts.iter().map(|&p| opt(p)));
    f.extend(
        [
            l.lr_actor,
            l.loss.loss,
            l.loss.policy,
            l.loss.value,
            l.loss.entropy,
            l.loss.approx_kl,
            l.loss.clip_frac,
            l.explained_variance,
            steps_per_s,
        ]
        .map(|x| format!("{x}")),
    );
    f.join(",")
}

fn io(what: &Path, e: impl std::fmt::Display) -> PpoError {
    PpoError::Config(format!("{}: {e}", what.display()))
}

fn write_json(path: &Path, value: &impl Serialize) -> Result<(), PpoError> {
    let text = serde_json::to_string(value).map_err(|e| io(path, e))?;
    // Write beside, then rename: a crash never leaves half a checkpoint.
    let tmp = path.with_extension("json.tmp");
    std::fs::write(&tmp, text).map_err(|e| io(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| io(path, e))
}

/// Write a run folder (`checkpoint.config.out`): `checkpoint.json`, and the
/// learner's `policy.json` (naming its source and scorer) and `policy.onnx`.
pub(super) fn write_policy_folder(checkpoint: &Checkpoint) -> Result<(), PpoError> {
    let out = &checkpoint.config.out;
    std::fs::create_dir_all(out).map_err(|e| io(out, e))?;
    write_json(&out.join("checkpoint.json"), checkpoint)?;
    let env_json = serde_json::to_value(&checkpoint.config.env).map_err(|e| io(out, e))?;
    let policy = PolicyFile {
        begun_from: checkpoint.begun_from.clone(),
        scorer_fingerprint: checkpoint.config.scorer_fingerprint.clone(),
        ..PolicyFile::from_learner(&checkpoint.learner, env_json)
    };
    policy.save(&out.join("policy.json"))?;
    super::onnx::save_policy_onnx(&policy, &out.join("policy.onnx"))
}

/// Read a run's checkpoint.
pub fn load_checkpoint(dir: &Path) -> Result<Checkpoint, PpoError> {
    read_checkpoint(dir).map(|(c, _)| c)
}

/// The checkpoint and the SHA-256 (hex) of its file's bytes.
fn read_checkpoint(dir: &Path) -> Result<(Checkpoint, String), PpoError> {
    let path = dir.join("checkpoint.json");
    let bytes = std::fs::read(&path).map_err(|e| io(&path, e))?;
    let checkpoint = serde_json::from_slice(&bytes).map_err(|e| io(&path, e))?;
    Ok((checkpoint, crate::identity::sha256_hex(&bytes)))
}

/// A [`Start::WarmStart`] from the run in `dir`, with its provenance.
pub fn warm_start_from(dir: &Path) -> Result<Start, PpoError> {
    let (source, checkpoint_sha256) = read_checkpoint(dir)?;
    let from = BegunFrom {
        dir: dir.display().to_string(),
        checkpoint_sha256,
        reward: source.config.env.reward.name().to_string(),
        seed: source.config.seed,
        global_step: source.learner.global_step,
        scorer_fingerprint: source.config.scorer_fingerprint.clone(),
        begun_from: source.begun_from.clone().map(Box::new),
    };
    Ok(Start::WarmStart {
        source: Box::new(source),
        from,
    })
}

/// Build the run's environments; the first builds the starts (the warm-up
/// and the scripted expert's drive) and the others share them.
pub fn environments(
    config: &ExcavatorConfig,
    envs: usize,
    threads: usize,
    scorer: Option<&Scorer>,
) -> Result<VecEnv<ExcavatorEnv>, PpoError> {
    let mut list = (0..envs)
        .map(|_| ExcavatorEnv::new(config.clone(), scorer.cloned()))
        .collect::<Result<Vec<_>, _>>()?;
    if let Some((first, rest)) = list.split_first_mut() {
        first.share_starts(rest.iter_mut())?;
    }
    VecEnv::new(list, threads)
}

impl Learner {
    /// A new learner (seeded as [`Learner::new`]) whose actor, log σ and
    /// observation statistics are `source`'s: the policy acts as the
    /// source's did, while the critic, both optimisers, the reward scaling
    /// and the step counters start fresh — the source's critic and return
    /// scale belong to its own reward. Fails when the source's actor does
    /// not have this run's shape (observation and action widths, hidden
    /// layers).
    pub fn warm_started(
        obs: usize,
        act: usize,
        hyper: Hyper,
        seed: u64,
        source: &Learner,
    ) -> Result<Self, PpoError> {
        let (ins, hidden, outs) = (
            source.net.actor.inputs(),
            &source.hyper.hidden,
            source.net.actor.outputs(),
        );
        if (ins, hidden, outs) != (obs, &hyper.hidden, act) {
            return Err(PpoError::Config(format!(
                "--warm-start: the source's actor is {ins} → {hidden:?} → {outs}, this run's {obs} → {:?} → {act}",
                hyper.hidden
            )));
        }
        let mut l = Self::new(obs, act, hyper, seed);
        l.net.actor = source.net.actor.clone();
        l.net.log_std = source.net.log_std.clone();
        l.obs_norm = source.obs_norm.clone();
        if l.hyper.anchor_kl > 0.0 {
            l.anchor = Some(source.net.actor.clone());
        }
        Ok(l)
    }
}

/// Updates a run of `total_steps` makes.
pub fn total_updates(h: &Hyper, total_steps: u64) -> usize {
    let per = (h.envs * h.rollout).max(1) as u64;
    total_steps.div_ceil(per).max(1) as usize
}

/// Where a run's learner comes from.
#[derive(Debug, Clone, Default)]
pub enum Start {
    /// New networks from the run's seed.
    #[default]
    Fresh,
    /// Go on from a checkpoint of the same run (same environment,
    /// hyperparameters and scorer): `--resume`.
    Resume(Box<Checkpoint>),
    /// Begin from another run's policy — its actor, log σ and observation
    /// statistics — with a fresh critic, optimisers, reward scaling and
    /// schedule (`Learner::warm_started`): `--warm-start`, e.g. a
    /// `dynamic+safety` run begun from a `task` policy that already drives
    /// the course. The source must observe what this run observes; `from`
    /// is recorded in the run's checkpoint and policy file
    /// ([`warm_start_from`] builds both).
    WarmStart {
        /// The source run's checkpoint.
        source: Box<Checkpoint>,
        /// Where it came from.
        from: BegunFrom,
    },
}

/// Train (fresh, resumed or warm-started, as `start` says), writing the
/// log, checkpoints and the policy into `config.out`; `on_update` sees each
/// log line and the steps per second of its update.
pub fn run(
    config: &TrainConfig,
    start: Start,
    scorer: Option<&Scorer>,
    mut on_update: impl FnMut(&UpdateLog, f64),
) -> Result<TrainOutcome, PpoError> {
    config.hyper.validate()?;
    std::fs::create_dir_all(&config.out).map_err(|e| io(&config.out, e))?;
    let mut envs = environments(&config.env, config.hyper.envs, config.threads, scorer)?;
    let (obs, act) = match envs.first() {
        Some(e) => (e.obs_dim(), e.act_dim()),
        None => return Err(PpoError::Config("no environments".into())),
    };
    let parts = envs.first().map(|e| e.reward_parts()).unwrap_or_default();
    let (mut learner, begun_from) = match start {
        Start::Resume(c) => {
            if c.config.env != config.env || c.config.hyper != config.hyper {
                return Err(PpoError::Config(
                    "--resume: the checkpoint's environment or hyperparameters differ from these"
                        .into(),
                ));
            }
            if c.config.scorer_fingerprint != config.scorer_fingerprint {
                return Err(PpoError::Config(
                    "--resume: the checkpoint was trained with another scorer (manifest fingerprint differs)".into(),
                ));
            }
            (c.learner, c.begun_from)
        }
        Start::WarmStart { source, from } => {
            if source.config.env.observation != config.env.observation {
                return Err(PpoError::Config(format!(
                    "--warm-start: the source observes {:?}, this run {:?}",
                    source.config.env.observation, config.env.observation
                )));
            }
            let learner = Learner::warm_started(
                obs,
                act,
                config.hyper.clone(),
                config.seed,
                &source.learner,
            )?;
            (learner, Some(from))
        }
        Start::Fresh => (
            Learner::new(obs, act, config.hyper.clone(), config.seed),
            None,
        ),
    };
    if config.hyper.anchor_kl > 0.0 && learner.anchor.is_none() {
        return Err(PpoError::Config(
            "--anchor-kl needs a warm start: the policy it keeps near".into(),
        ));
    }
    if let Some(n) = config.hyper.anchor_actions.filter(|n| *n > act) {
        return Err(PpoError::Config(format!(
            "--anchor-actions {n}: this environment has {act} actions"
        )));
    }
    let total = total_updates(&config.hyper, config.total_steps);
    let log_path = config.out.join("log.csv");
    let fresh = learner.updates_done == 0 || !log_path.exists();
    let mut log = std::fs::OpenOptions::new()
        .create(true)
        .append(!fresh)
        .write(true)
        .truncate(fresh)
        .open(&log_path)
        .map_err(|e| io(&log_path, e))?;
    if fresh {
        writeln!(log, "{}", csv_header(&parts)).map_err(|e| io(&log_path, e))?;
    }
    let mut all = Vec::new();
    let mut state = learner.start(&mut envs)?;
    while learner.updates_done < total {
        let chunk = config
            .checkpoint_every
            .max(1)
            .min(total - learner.updates_done);
        let mut started = std::time::Instant::now();
        let per_update = (config.hyper.envs * config.hyper.rollout) as f64;
        let mut write_err = None;
        let logs = learner.train(&mut envs, &mut state, chunk, total, |l| {
            let sps = per_update / started.elapsed().as_secs_f64().max(1e-9);
            started = std::time::Instant::now();
            if let Err(e) = writeln!(log, "{}", csv_line(l, sps)) {
                write_err = Some(io(&log_path, e));
            }
            on_update(l, sps);
        })?;
        if let Some(e) = write_err {
            return Err(e);
        }
        all.extend(logs);
        write_policy_folder(&Checkpoint {
            config: config.clone(),
            learner: learner.clone(),
            begun_from: begun_from.clone(),
        })?;
    }
    Ok(TrainOutcome { logs: all, learner })
}
