//! Vortex sessions as the scorer's input: scoring a file's sessions
//! (`excaval score`, `POST /api/score`) and labelling them for evaluation.
//! The adapter lives here, with the file format; the scorer knows no files.

use serde::Serialize;

use crate::score::evaluate::LabelledSession;
use crate::score::{ScoreError, Scorer};
use crate::vortex::VortexSession;

/// One session of a scored file: the `excaval score --json` object.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FileSessionScore {
    /// Session id.
    pub session: String,
    /// Session dynamic display score, 0–100.
    pub dynamic: f64,
    /// Session safety display score, 0–100.
    pub safety: f64,
    /// Session learned score, the mean of the two.
    pub learned: f64,
    /// Rubric total: the file's own, else recomputed from its counters.
    pub rubric: f64,
    /// Model points scored.
    pub points: usize,
}

/// Score every session read from a Vortex file.
pub fn score_sessions(
    scorer: &Scorer,
    sessions: &[VortexSession],
) -> Result<Vec<FileSessionScore>, ScoreError> {
    let rubric = crate::Rubric::arc_swipe();
    sessions
        .iter()
        .map(|s| {
            let scored = scorer.score_session(&s.samples())?;
            Ok(FileSessionScore {
                session: s.id.clone(),
                dynamic: scored.dynamic,
                safety: scored.safety,
                learned: scored.learned,
                rubric: s.file_score.unwrap_or_else(|| s.assess(&rubric).total),
                points: scored.points,
            })
        })
        .collect()
}

/// A session read from a Vortex file: its trainee (or `vortex-<id>`),
/// the file's score (or the rubric recomputed from its counters), and
/// whether it `completed` its course ([`crate::vortex::completed`]).
pub fn labelled(s: &VortexSession, rubric: &crate::Rubric, completed: bool) -> LabelledSession {
    LabelledSession {
        completed,
        id: s.id.clone(),
        operator: s
            .trainee
            .clone()
            .unwrap_or_else(|| format!("vortex-{}", s.id)),
        rubric: s.file_score.unwrap_or_else(|| s.assess(rubric).total),
        samples: s.samples(),
    }
}
