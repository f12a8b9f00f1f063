//! The events an imported session's counters imply: a Vortex file records
//! no events, only cumulative counters, so each rise of a counter between
//! two rows is that many events at the later row, stored as the live path
//! stores the simulator's events.

use serde_json::json;

use crate::sim::course::START_GOALS as START;
use crate::sim::exercise::ExerciseEvent;
use crate::sim::infractions::Infraction;
use crate::sim::metrics::INFRACTION_COUNTERS;
use crate::sim::SimEvent;
use crate::vortex::{VortexSession, GOALS};

/// Most events one imported session may imply. The real sessions imply a
/// few dozen; a file past this is broken (a counter of a million in one
/// row) and is refused rather than stored as millions of rows.
pub const MAX_DERIVED_EVENTS: usize = 10_000;

/// The counter of arc restarts.
const ARC_RESTARTS: &str = INFRACTION_COUNTERS[5];

/// One event implied by a counter's rise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DerivedEvent {
    /// What the simulator emits for the same happening: an infraction
    /// (no pole or ball index: the file does not say which), or a goal
    /// met as the gate passed (goals are met in order and goal 1 is the
    /// start, so the n-th goal is gate n − 2, as the simulator counts).
    Sim(SimEvent),
    /// An arc restart. The simulator's event names the arc and the gate
    /// expected; the file says neither, so both are stored as `null`.
    ArcRestarted,
}

impl DerivedEvent {
    /// The kind as stored (`infraction`, `exercise`), as
    /// [`SimEvent::kind`] names it.
    pub fn kind(&self) -> &'static str {
        match self {
            Self::Sim(e) => e.kind(),
            Self::ArcRestarted => "exercise",
        }
    }

    /// The stored detail: the simulator event's JSON, or for an arc
    /// restart the same shape with the unknown arc and gate `null`.
    pub fn detail(&self) -> serde_json::Value {
        match self {
            Self::Sim(e) => serde_json::to_value(e).unwrap_or_default(),
            Self::ArcRestarted => json!({
                "type": "exercise",
                "event": {"kind": "arc_restarted", "arc": null, "expected_gate": null},
            }),
        }
    }
}

/// An event at row `row` of its session (the row's index is the stored
/// sample's step), at the row's time, s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RowEvent {
    /// Row index, the stored step.
    pub row: usize,
    /// The row's `Time Step`, s.
    pub time: f64,
    /// What happened.
    pub event: DerivedEvent,
}

/// Too many events implied ([`MAX_DERIVED_EVENTS`]).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("its counters imply more than {limit} events (at row {row})")]
pub struct TooManyEvents {
    /// The limit.
    pub limit: usize,
    /// The 0-based row where it was passed.
    pub row: usize,
}

/// What a counter's rise means, per counter: the infraction counters and
/// the arc restarts, in the order reports list them, then goals.
fn meaning(counter: &str, goals_after: f64) -> Option<DerivedEvent> {
    let infraction = |i| {
        Some(DerivedEvent::Sim(SimEvent::Infraction {
            infraction: i,
            index: None,
        }))
    };
    match counter {
        "Number of poles touched" => infraction(Infraction::PoleTouched),
        "Number of poles that fell over" => infraction(Infraction::PoleFell),
        "Number of tennis balls knocked over by operator" => infraction(Infraction::BallKnocked),
        "Number of equipment collisions" => infraction(Infraction::EquipmentCollision),
        "Collisions with environment" => infraction(Infraction::EnvironmentCollision),
        ARC_RESTARTS => Some(DerivedEvent::ArcRestarted),
        // The start is goal 1 (Vortex counts it from t = 0): the n-th goal
        // is gate n − 1 − START_GOALS.
        GOALS if goals_after <= START as f64 => None,
        GOALS => Some(DerivedEvent::Sim(SimEvent::Exercise {
            event: ExerciseEvent::GatePassed {
                gate: (goals_after - 1.0 - START as f64) as usize,
            },
        })),
        _ => None,
    }
}

/// Every event `session`'s counters imply, in row order (within a row,
/// in the order of [`INFRACTION_COUNTERS`], then goals). A counter counts
/// from 0 at the session's start (the goals from 1, the start); a rise by
/// k whole counts in one row is
/// k events there; a fall (a broken file) implies none and the counter
/// counts on from its new value.
pub fn derive_events(session: &VortexSession) -> Result<Vec<RowEvent>, TooManyEvents> {
    let counters: Vec<(&str, usize)> = INFRACTION_COUNTERS
        .iter()
        .chain(std::iter::once(&GOALS))
        .filter_map(|name| session.column(name).map(|j| (*name, j)))
        .collect();
    let mut before: Vec<f64> = counters
        .iter()
        .map(|(name, _)| if *name == GOALS { START as f64 } else { 0.0 })
        .collect();
    let mut out = Vec::new();
    for (row, (time, values)) in session.times.iter().zip(&session.rows).enumerate() {
        for ((name, j), prev) in counters.iter().zip(before.iter_mut()) {
            let Some(value) = values.get(*j) else {
                continue;
            };
            let now = value.floor();
            let rise = now - *prev;
            *prev = now;
            if rise < 1.0 {
                continue;
            }
            if rise > (MAX_DERIVED_EVENTS - out.len()) as f64 {
                return Err(TooManyEvents {
                    limit: MAX_DERIVED_EVENTS,
                    row,
                });
            }
            for k in 0..rise as usize {
                // The goal each rise reaches, one by one.
                let goals_after = now - rise + 1.0 + k as f64;
                if let Some(event) = meaning(name, goals_after) {
                    out.push(RowEvent {
                        row,
                        time: *time,
                        event,
                    });
                }
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn session(columns: &[&str], rows: Vec<Vec<f64>>) -> VortexSession {
        VortexSession {
            id: "s".into(),
            trainee: None,
            header: Vec::new(),
            file_score: None,
            columns: columns.iter().map(|c| c.to_string()).collect(),
            times: (0..rows.len()).map(|i| i as f64 * 1.5).collect(),
            rows,
        }
    }

    #[test]
    fn a_rise_by_k_in_one_row_is_k_events_at_that_rows_time() {
        let s = session(
            &["Number of poles touched", GOALS],
            vec![
                vec![0.0, 1.0],
                vec![2.0, 1.0],
                vec![2.0, 2.0],
                vec![1.0, 4.0],
            ],
        );
        let got = derive_events(&s).expect("events");
        let touch = DerivedEvent::Sim(SimEvent::Infraction {
            infraction: Infraction::PoleTouched,
            index: None,
        });
        let gate = |gate| {
            DerivedEvent::Sim(SimEvent::Exercise {
                event: ExerciseEvent::GatePassed { gate },
            })
        };
        let at: Vec<(usize, f64, DerivedEvent)> =
            got.iter().map(|e| (e.row, e.time, e.event)).collect();
        assert_eq!(
            at,
            [
                (1, 1.5, touch),
                (1, 1.5, touch),
                (2, 3.0, gate(0)),
                // The fall from 2 to 1 touches implies nothing.
                (3, 4.5, gate(1)),
                (3, 4.5, gate(2)),
            ]
        );
    }

    #[test]
    fn an_arc_restart_is_stored_in_the_simulators_shape_with_what_the_file_cannot_say_null() {
        let d = DerivedEvent::ArcRestarted.detail();
        assert_eq!(DerivedEvent::ArcRestarted.kind(), "exercise");
        assert_eq!(d["type"], "exercise");
        assert_eq!(d["event"]["kind"], "arc_restarted");
        assert!(d["event"]["arc"].is_null() && d["event"]["expected_gate"].is_null());
    }

    /// Regression guard: a broken counter must not become millions of rows.
    #[test]
    fn a_counter_rising_past_the_limit_is_refused() {
        let s = session(
            &["Collisions with environment"],
            vec![vec![0.0], vec![1e12]],
        );
        assert_eq!(
            derive_events(&s),
            Err(TooManyEvents {
                limit: MAX_DERIVED_EVENTS,
                row: 1
            })
        );
    }
}
