//! A population of synthetic operators driven headless, in parallel, with
//! results that do not depend on the number of threads or their timing.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use serde::Serialize;

use crate::operators::headless::{run_profile, Recording, SessionSummary};
use crate::operators::{draw_profiles, SkillProfile};
use crate::sim::{Metrics, SimConfig, SimError};
use crate::storage::{now_ms, push_sample, Storage, StorageError, StoredSummary, WriteOp};

pub use crate::stats::spearman;

/// Sessions per operator by default: enough for the learned scorer to hold
/// some of an operator's sessions out.
pub const DEFAULT_SESSIONS: usize = 3;

/// When operators turn the key, s after the session starts: uniform over
/// this range, drawn per session. Real Vortex sessions record the engine
/// off for their first 2–11 samples (1 Hz, n = 8). A sample's extremes lie
/// inside the range it was drawn from, so the range is the unbiased
/// estimate of a uniform's bounds from them, min − (max − min)/(n − 1) to
/// max + (max − min)/(n − 1) — not the observed 2–11 themselves.
pub const KEY_ON_RANGE: [f64; 2] = [0.7, 12.3];

/// How a session's hesitation before the first stick input varies around
/// the operator's ([`SkillProfile::start_hesitation`]): a factor uniform
/// over this range, drawn per session.
pub const HESITATION_RANGE: [f64; 2] = [0.5, 1.5];

/// What to run.
#[derive(Debug, Clone)]
pub struct PopulationConfig {
    /// Operators drawn.
    pub operators: usize,
    /// Sessions per operator (each on its own course).
    pub sessions: usize,
    /// Seed of the whole population: profiles, courses, hand noise.
    pub seed: u64,
    /// Simulator configuration of every session.
    pub sim: SimConfig,
    /// Worker threads (0: one per core).
    pub threads: usize,
    /// Scale of the operators' arc-radius misjudgement
    /// ([`SkillProfile::misjudgement`](super::SkillProfile)): 1 draws it as
    /// the skill profiles define it (0.15 of the radius at the novice end,
    /// none at the expert end; the default, the population
    /// docs/FIDELITY.md compares with real sessions), 0 leaves every
    /// operator judging the arcs exactly ([`PopulationConfig::scorer_training`],
    /// the population the committed models are trained on: docs/SIMULATOR.md,
    /// "A novice misjudges each arc's radius").
    pub misjudgement: f64,
}

impl Default for PopulationConfig {
    fn default() -> Self {
        Self {
            operators: 40,
            sessions: DEFAULT_SESSIONS,
            seed: 7,
            sim: SimConfig::default(),
            threads: 0,
            misjudgement: 1.0,
        }
    }
}

impl PopulationConfig {
    /// The population `make models` trains the learned scorer on: the
    /// default's 40 operators × 3 sessions of seed 7, judging the arcs
    /// exactly (misjudgement scale 0). Trained on it, the scorer ranks
    /// held-out misjudging populations better than retrained on one
    /// (session 21, models/README.md "Which population trains the
    /// scorer").
    pub fn scorer_training() -> Self {
        Self {
            misjudgement: 0.0,
            ..Self::default()
        }
    }
}

/// One session of one synthetic operator.
#[derive(Debug, Clone)]
pub struct SyntheticSession {
    /// Operator id, `op-NN` (0-based, in population order).
    pub operator: String,
    /// Index of the operator in the population.
    pub operator_index: usize,
    /// Index of the session among the operator's sessions.
    pub session_index: usize,
    /// The operator's profile.
    pub profile: SkillProfile,
    /// Its scalar skill index (higher is better).
    pub skill: f64,
    /// Seed of the operator's hand noise and lapses in this session.
    pub operator_seed: u64,
    /// Summary of the session.
    pub summary: SessionSummary,
    /// Samples and events.
    pub recording: Recording,
}

/// The `excaval simulate --operators N --json` object of one session.
#[derive(Debug, Clone, Serialize)]
pub struct SessionReport<'a> {
    /// Operator id.
    pub operator: &'a str,
    /// Scalar skill index (higher is better).
    pub skill: f64,
    /// Rubric total (0 best … −100).
    pub score: f64,
    /// Expert session: completed with a total above −25.
    pub expert: bool,
    /// Course seed.
    pub seed: u64,
    /// Final value of every Vortex-named metric.
    pub summary: &'a Metrics,
}

impl SyntheticSession {
    /// The trainee id it is stored under: `syn<population seed>-op-NN`.
    pub fn trainee_id(&self, population_seed: u64) -> String {
        format!("syn{population_seed}-{}", self.operator)
    }

    /// The session id it is stored under: `<trainee id>-s<session index>`.
    pub fn session_id(&self, population_seed: u64) -> String {
        format!(
            "{}-s{}",
            self.trainee_id(population_seed),
            self.session_index
        )
    }

    /// Its `--json` object.
    pub fn report(&self) -> SessionReport<'_> {
        SessionReport {
            operator: &self.operator,
            skill: self.skill,
            score: self.summary.score,
            expert: self.summary.expert,
            seed: self.summary.seed,
            summary: &self.summary.summary,
        }
    }
}

/// SplitMix64: independent, well-spread seeds from one seed and an index.
fn derive_seed(seed: u64, stream: u64) -> u64 {
    let mut z = seed
        .wrapping_add(stream.wrapping_mul(0x9E37_79B9_7F4A_7C15))
        .wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Run the population. `progress(done, total)` is called from the worker
/// threads after each session. Sessions come back in (operator, session)
/// order whatever the threads did.
pub fn run(
    config: &PopulationConfig,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Vec<SyntheticSession>, SimError> {
    // Refused before anything runs; every profile drawn is checked too, so
    // a scale that puts the novices past the parameter's range is as well.
    if !(config.misjudgement.is_finite() && config.misjudgement >= 0.0) {
        return Err(SimError::Config(format!(
            "misjudgement scale = {} is not a finite number ≥ 0",
            config.misjudgement
        )));
    }
    let profiles = draw_profiles(config.operators, config.seed, config.misjudgement);
    if let Some(e) = profiles.iter().find_map(|p| p.validate().err()) {
        return Err(SimError::Config(format!(
            "misjudgement scale = {}: {e}",
            config.misjudgement
        )));
    }
    let jobs: Vec<(usize, usize)> = (0..config.operators)
        .flat_map(|o| (0..config.sessions).map(move |s| (o, s)))
        .collect();
    let threads = match config.threads {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        n => n,
    }
    .min(jobs.len().max(1));
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<SyntheticSession, SimError>>>> =
        Mutex::new((0..jobs.len()).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..threads {
            scope.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::Relaxed);
                let Some(&(o, s)) = jobs.get(k) else {
                    return;
                };
                let result = one(config, &profiles[o], o, s);
                if let Ok(mut r) = results.lock() {
                    r[k] = Some(result);
                }
                progress(done.fetch_add(1, Ordering::Relaxed) + 1, jobs.len());
            });
        }
    });
    let results = results.into_inner().unwrap_or_else(|p| p.into_inner());
    results
        .into_iter()
        .map(|r| r.unwrap_or_else(|| Err(SimError::Config("a worker thread panicked".into()))))
        .collect()
}

fn one(
    config: &PopulationConfig,
    profile: &SkillProfile,
    o: usize,
    s: usize,
) -> Result<SyntheticSession, SimError> {
    let stream = (o * config.sessions.max(1) + s) as u64;
    let course_seed = derive_seed(config.seed, 2 * stream) >> 1;
    let operator_seed = derive_seed(config.seed, 2 * stream + 1);
    let operator = format!("op-{o:02}");
    let mut sim = config.sim.clone();
    // Its own stream, so the key-on time leaves the course and the hand
    // noise as they are.
    let u = (derive_seed(operator_seed, 1) >> 11) as f64 / (1u64 << 53) as f64;
    sim.engine.start_delay = KEY_ON_RANGE[0] + u * (KEY_ON_RANGE[1] - KEY_ON_RANGE[0]);
    let v = (derive_seed(operator_seed, 2) >> 11) as f64 / (1u64 << 53) as f64;
    let mut session_profile = profile.clone();
    session_profile.start_hesitation *=
        HESITATION_RANGE[0] + v * (HESITATION_RANGE[1] - HESITATION_RANGE[0]);
    let (summary, recording) =
        run_profile(sim, &operator, &session_profile, course_seed, operator_seed)?;
    Ok(SyntheticSession {
        operator,
        operator_index: o,
        session_index: s,
        skill: profile.skill_index(),
        profile: profile.clone(),
        operator_seed,
        summary,
        recording,
    })
}

/// A session of a synthetic population of `population_seed`, under the
/// ids it is stored and exported with.
pub fn labelled(
    s: &SyntheticSession,
    population_seed: u64,
) -> crate::score::evaluate::LabelledSession {
    crate::score::evaluate::LabelledSession {
        completed: s.summary.status == "completed",
        id: s.session_id(population_seed),
        operator: s.trainee_id(population_seed),
        rubric: s.summary.score,
        samples: s
            .recording
            .samples
            .iter()
            .map(|x| (x.time, x.metrics.clone()))
            .collect(),
    }
}

/// Store a synthetic population (source `synthetic`, the skill profile
/// in `origin`) like live sessions: trainee, session, samples, scores,
/// events and the final summary. Returns how many sessions.
pub fn store(
    storage: &Storage,
    sessions: &[SyntheticSession],
    population_seed: u64,
) -> Result<usize, StorageError> {
    let now = now_ms();
    let mut ops = Vec::new();
    for s in sessions {
        let trainee_id = s.trainee_id(population_seed);
        let id = s.session_id(population_seed);
        crate::identity::check_id("trainee id", &trainee_id)?;
        crate::identity::check_id("session id", &id)?;
        let origin = serde_json::json!({
            "population_seed": population_seed,
            "operator": s.operator,
            "skill": s.skill,
            "operator_seed": s.operator_seed,
            "profile": s.profile,
        });
        ops.push(WriteOp::Trainee {
            id: trainee_id.clone(),
            name: format!("Synthetic {} (population {population_seed})", s.operator),
            now_ms: now,
        });
        ops.push(WriteOp::SessionStarted {
            id: id.clone(),
            trainee_id,
            exercise: "arc_swipe".into(),
            seed: s.summary.seed,
            started_ms: now,
            source: "synthetic".into(),
            token: None,
            origin: Some(origin.to_string()),
        });
        let mut last = 0.0;
        for sample in &s.recording.samples {
            let metrics_json = to_json(&sample.metrics)?;
            let total = Some(sample.metrics.score);
            push_sample(
                &mut ops,
                &id,
                sample.step,
                sample.time,
                metrics_json,
                total,
                &mut last,
            );
        }
        for e in &s.recording.events {
            ops.push(WriteOp::Event {
                session_id: id.clone(),
                step: e.step,
                time: e.time,
                kind: e.event.kind().into(),
                detail_json: to_json(&e.event)?,
            });
        }
        let sum = &s.summary;
        ops.push(WriteOp::SessionEnded {
            id,
            ended_ms: now + (sum.summary.exercise_time * 1000.0) as i64,
            summary: StoredSummary {
                status: status(&sum.status)?,
                steps: sum.steps,
                score: sum.score,
                expert: sum.expert,
                breakdown: sum.breakdown.clone(),
                metrics: sum.summary.by_name(),
                learned: None,
                file_score: None,
                not_judged: Vec::new(),
            },
        });
    }
    storage.write_all(&ops)?;
    Ok(sessions.len())
}

/// A headless run's status (`completed`, `time_up`, `failed`, `ended`) as storage knows
/// it; a name it does not know is refused rather than stored as another.
fn status(name: &str) -> Result<crate::storage::SessionStatus, StorageError> {
    name.parse()
        .map_err(|e: crate::storage::UnknownStatus| StorageError::Corrupt {
            table: "sessions",
            why: e.to_string(),
        })
}

fn to_json<T: serde::Serialize>(v: &T) -> Result<String, StorageError> {
    serde_json::to_string(v).map_err(|e| StorageError::Corrupt {
        table: "samples",
        why: e.to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derived_seeds_differ_per_stream() {
        let s: std::collections::HashSet<u64> = (0..1000).map(|k| derive_seed(7, k)).collect();
        assert_eq!(s.len(), 1000);
    }

    #[test]
    fn the_scorers_training_population_is_the_default_without_misjudgement() {
        // `make models` runs `simulate --operators 40 --sessions 3 --seed 7
        // --misjudgement 0` and `excaval evaluate` regenerates this config:
        // they must be one population (the fingerprint test hashes the
        // Makefile's), and the default must be the misjudging one.
        let (training, default) = (
            PopulationConfig::scorer_training(),
            PopulationConfig::default(),
        );
        assert_eq!(training.misjudgement, 0.0);
        assert_eq!(default.misjudgement, 1.0);
        assert_eq!(
            (training.operators, training.sessions, training.seed),
            (40, 3, 7)
        );
        assert_eq!(
            (default.operators, default.sessions, default.seed),
            (training.operators, training.sessions, training.seed)
        );
    }
}
