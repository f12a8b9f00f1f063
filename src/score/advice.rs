//! What a trainee is told: the dynamics feature furthest outside the
//! experts' range, and the infraction that cost the safety score.

use super::manifest::{self, Manifest};

/// Short names for advice.
fn short(name: &str) -> &str {
    match name {
        "Engine Average Power" => "average power",
        "Engine Torque Average" => "average torque",
        "Fuel Consumption Rate Average" => "average fuel rate",
        "Current Engine Power" => "engine power",
        "Engine Torque" => "engine torque",
        "Engine RPM (%)" => "engine speed",
        "Number of poles touched" => "poles touched",
        "Number of poles that fell over" => "poles knocked over",
        "Number of tennis balls knocked over by operator" => "balls knocked off",
        "Number of equipment collisions" => "hits on your own machine",
        "Collisions with environment" => "ground strikes",
        "Exercise Number of goals met" => "pace",
        other => other,
    }
}

/// Dynamics features the model reads as context, never advised on: the
/// session's average engine speed is the dial, a habit (the training
/// experts may all have used one setting), and the model reads it only to
/// judge pace and torque against the experts' at the same setting.
const CONTEXT_FEATURES: [&str; 1] = ["Engine RPM Average"];

/// The dynamics feature furthest outside its expert range, relative to the
/// range's width (context features left out).
pub(super) fn dynamic_advice(m: &Manifest, latest: &[f64]) -> Option<String> {
    let mut worst: Option<(f64, usize)> = None;
    for (j, (v, [lo, hi])) in latest.iter().zip(&m.dynamics.expert_range).enumerate() {
        if m.dynamics
            .features
            .get(j)
            .is_some_and(|f| CONTEXT_FEATURES.contains(&f.as_str()))
        {
            continue;
        }
        let width = (hi - lo).max(1e-9);
        let out = if v > hi {
            (v - hi) / width
        } else if v < lo {
            (lo - v) / width
        } else {
            0.0
        };
        if out > 0.0 && worst.is_none_or(|(w, _)| out > w) {
            worst = Some((out, j));
        }
    }
    let (_, j) = worst?;
    let [lo, hi] = m.dynamics.expert_range[j];
    let name = &m.dynamics.features[j];
    let dir = match (latest[j] > hi, name.as_str()) {
        (false, "Exercise Number of goals met") => "keep moving to the next gate",
        (true, "Exercise Number of goals met") => "slow down and stay clean",
        (true, _) => "ease off",
        (false, _) => "work more steadily",
    };
    Some(format!(
        "{} {}; experts {}–{}: {dir}",
        short(name),
        shown(name, latest[j]),
        shown(name, lo),
        shown(name, hi)
    ))
}

/// A dynamics feature's value as a trainee reads it, with its unit: the
/// Vortex averages in percent, power in kW (the metric is in W), torque in
/// N·m, engine speed in rpm.
fn shown(name: &str, v: f64) -> String {
    match name {
        "Current Engine Power" => format!("{:.0} kW", v / 1000.0),
        "Engine Torque" => format!("{v:.0} N·m"),
        "Engine RPM (%)" => format!("{v:.0} rpm"),
        // A dynamics feature only as its per-minute rate.
        "Exercise Number of goals met" => format!("{v:.1} goals/min"),
        _ => format!("{v:.0} %"),
    }
}

/// The infraction with the most occurrences in what the safety model
/// counts (the session so far, or the window).
pub(super) fn safety_advice(m: &Manifest, counts: &[f32], cost: f64) -> Option<String> {
    let (j, n) = counts
        .iter()
        .enumerate()
        .filter(|(_, c)| **c > 0.0)
        .max_by(|a, b| a.1.total_cmp(b.1))?;
    let over = match m.safety.counts {
        manifest::SafetyCounts::Session => "this session".to_string(),
        manifest::SafetyCounts::Window => {
            format!("in the last {:.0} s", m.window as f64 / m.sample_rate_hz)
        }
    };
    Some(format!(
        "{}: {n:.0} {over} (learned safety score −{cost:.0} of 100)",
        short(&m.safety.features[j])
    ))
}
