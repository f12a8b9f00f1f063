//! Per-session features: the one function ([`features`]) that turns a
//! session's per-step Vortex metrics into the numbers the fidelity report
//! compares, the same code for real and synthetic sessions.
//!
//! Rate independence: real Vortex files are ≈ 1 Hz, synthetic sessions are
//! recorded at `sim::RECORD_EVERY` (10 Hz). Every feature is computed on
//! the session resampled to 1 Hz with the scorer's rule
//! ([`crate::score::resample`], sample-and-hold from the first sample), and
//! every time is in seconds, so a 10 Hz session and a 1 Hz one of the same
//! behaviour give the same features (to the 1 s grid).

use crate::sim::metrics::INFRACTION_COUNTERS;
use crate::sim::Metrics;

use super::FidelityError;

/// An engine counts as running above this speed, rpm (the Vortex files'
/// rule, [`crate::vortex::RUNNING_RPM`]).
pub use crate::vortex::RUNNING_RPM;

/// Two infraction rises at most this far apart, s, are in one burst.
pub const BURST_WINDOW_S: f64 = 2.0;

/// The time of the "60-s" values of the running averages, s of session
/// time: their start transient has settled by then in the real data.
pub const SETTLE_TIME_S: f64 = 60.0;

/// P/(T·ω) is taken only where T·ω is above this, W: near zero the ratio is
/// rounding noise.
const MIN_POWER_FOR_RATIO_W: f64 = 1000.0;

/// The metrics [`features`] reads that a Vortex wide file need not have
/// (the reader requires the others): a file without them cannot be
/// compared.
pub const ENGINE_COLUMNS: [&str; 4] = [
    "Engine RPM (%)",
    "Engine Torque",
    "Current Engine Power",
    "Total time machine was left idling",
];

/// One feature: its name (as the report and `--json` name it), unit and
/// definition.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Feature {
    /// Name, `snake_case`.
    pub name: &'static str,
    /// Unit, as the report prints it.
    pub unit: &'static str,
    /// Definition, one sentence.
    pub about: &'static str,
}

const fn f(name: &'static str, unit: &'static str, about: &'static str) -> Feature {
    Feature { name, unit, about }
}

/// Every feature, in the order [`features`] returns them.
pub const FEATURES: [Feature; 22] = [
    f("duration", "s", "final `Exercise Time`"),
    f("goals", "", "final `Exercise Number of goals met`"),
    f("goals_per_min", "1/min", "goals ÷ duration"),
    f("poles_touched", "", "final `Number of poles touched`"),
    f("poles_fell", "", "final `Number of poles that fell over`"),
    f("balls_knocked", "", "final `Number of tennis balls knocked over by operator`"),
    f(
        "equipment_collisions",
        "",
        "final `Number of equipment collisions` (two different counts: in a Vortex file the exercise scene's counter, in ours the bucket or stick touching the machine itself, Vortex's `Bucket Self Contact`: docs/SIMULATOR.md)",
    ),
    f("environment_collisions", "", "final `Collisions with environment`"),
    f("arc_restarts", "", "final `Number of times user had to restart an arc`"),
    f(
        "burstiness",
        "",
        "fraction of the unit rises of the six counters above that have another rise within 2 s (0 with fewer than 2 rises)",
    ),
    f("idle_time", "s", "final `Total time machine was left idling`"),
    f(
        "engine_speed",
        "rpm",
        "median `Engine RPM (%)` while running (> 100 rpm), to the rpm",
    ),
    f("power_avg_final", "%", "final `Engine Average Power`"),
    f("torque_avg_final", "%", "final `Engine Torque Average`"),
    f("fuel_avg_final", "L/h", "final `Fuel Consumption Rate Average`"),
    f("power_avg_60s", "%", "`Engine Average Power` at 60 s (final when shorter)"),
    f("torque_avg_60s", "%", "`Engine Torque Average` at 60 s (final when shorter)"),
    f("fuel_avg_60s", "L/h", "`Fuel Consumption Rate Average` at 60 s (final when shorter)"),
    f("no_load_torque", "N·m", "5th percentile of `Engine Torque` while running"),
    f(
        "working_torque",
        "N·m",
        "90th percentile of `Engine Torque` while running (how hard the working load is, which the averages hide)",
    ),
    f(
        "power_ratio",
        "",
        "median `Current Engine Power` ÷ (`Engine Torque` · ω), ω = rpm · 2π/60, where T·ω > 1 kW",
    ),
    f("engine_off_start", "s", "time from the first sample to the first with rpm > 100"),
];

/// Index of the feature called `name` in [`FEATURES`].
pub fn index(name: &str) -> Option<usize> {
    FEATURES.iter().position(|f| f.name == name)
}

/// One session's features, in the order of [`FEATURES`]; `None` where a
/// feature is undefined for it (an engine that never runs has no speed
/// setting).
pub type SessionFeatures = Vec<Option<f64>>;

/// The features of one session from its samples `(time s, metrics)` in
/// time order. Errors: no samples, or times that are not increasing.
pub fn features(samples: &[(f64, Metrics)]) -> Result<SessionFeatures, FidelityError> {
    Ok(features_on(&Grid::new(samples)?, samples))
}

/// A session's features and its diagnostics, from one resampling: what the
/// fidelity comparison measures of every session. `has_height` as for
/// [`diagnostics`]; errors as [`features`].
pub fn measure(
    samples: &[(f64, Metrics)],
    has_height: bool,
) -> Result<(SessionFeatures, SessionFeatures), FidelityError> {
    let grid = Grid::new(samples)?;
    Ok((
        features_on(&grid, samples),
        diagnostics_on(&grid, samples, has_height),
    ))
}

/// [`features`] on `grid`, the 1 Hz resampling of `samples` (not empty).
fn features_on(grid: &Grid, samples: &[(f64, Metrics)]) -> SessionFeatures {
    let (t, col) = (&grid.t, |name: &str| grid.col(name));
    // Final values from the last recorded sample, not the 1 Hz grid: a
    // session that ends between two grid points (the simulator's last goal
    // falls on any step) would otherwise lose its final second.
    let final_metrics = &samples[samples.len() - 1].1;
    let last = |name: &str| final_metrics.get(name);
    // The grid point held at SETTLE_TIME_S: the last one at or before it.
    let settled = t
        .iter()
        .rposition(|&x| x <= SETTLE_TIME_S + 1e-9)
        .unwrap_or(0);
    let at_settled = |name: &str| col(name).get(settled).copied();

    let duration = last("Exercise Time");
    let goals = last("Exercise Number of goals met");
    let goals_per_min = match (goals, duration) {
        (Some(g), Some(d)) if d > 0.0 => Some(g / (d / 60.0)),
        _ => None,
    };

    let rpm = col("Engine RPM (%)");
    let torque = col("Engine Torque");
    let power = col("Current Engine Power");
    let running = grid.running();
    let median = |v: Vec<f64>| (!v.is_empty()).then(|| crate::stats::percentiles(&v, [0.5])[0]);
    // To the rpm: it names the setting a session ran at, and a real
    // readout's few hundredths of jitter around it (1,800.06) are not
    // another setting than the simulator's exact 1,800.
    let engine_speed = median(running.iter().map(|&i| rpm[i]).collect()).map(f64::round);
    let [no_load_torque, working_torque] = if running.is_empty() {
        [None, None]
    } else {
        let v: Vec<f64> = running.iter().map(|&i| torque[i]).collect();
        crate::stats::percentiles(&v, [0.05, 0.9]).map(Some)
    };
    let power_ratio = median(
        running
            .iter()
            .filter_map(|&i| {
                let omega = rpm[i] * std::f64::consts::TAU / 60.0;
                let tw = torque[i] * omega;
                (tw > MIN_POWER_FOR_RATIO_W).then(|| power[i] / tw)
            })
            .collect(),
    );
    let engine_off_start = running.first().map(|&i| t[i] - t[0]);

    let mut out: SessionFeatures = vec![duration, goals, goals_per_min];
    out.extend(INFRACTION_COUNTERS.iter().map(|c| last(c)));
    out.push(Some(burstiness(t, &INFRACTION_COUNTERS.map(col))));
    out.push(last("Total time machine was left idling"));
    out.push(engine_speed);
    for name in AVERAGES {
        out.push(last(name));
    }
    for name in AVERAGES {
        out.push(at_settled(name));
    }
    out.extend([
        no_load_torque,
        working_torque,
        power_ratio,
        engine_off_start,
    ]);
    debug_assert_eq!(out.len(), FEATURES.len());
    out
}

/// A session resampled to the 1 Hz grid every feature is computed on.
struct Grid {
    /// Grid times, s.
    t: Vec<f64>,
    /// Every metric at each grid time, in the order of [`Metrics::NAMES`].
    rows: Vec<Vec<f64>>,
}

impl Grid {
    fn new(samples: &[(f64, Metrics)]) -> Result<Self, FidelityError> {
        if samples.is_empty() {
            return Err(FidelityError::NoSamples);
        }
        let times: Vec<f64> = samples.iter().map(|(t, _)| *t).collect();
        let rows: Vec<Vec<f64>> = samples.iter().map(|(_, m)| m.values()).collect();
        let (t, rows) = crate::score::resample::resample(&times, &rows, 1.0)?;
        Ok(Self { t, rows })
    }

    /// The metric `name` at every grid time (0 for a name we do not know).
    fn col(&self, name: &str) -> Vec<f64> {
        let j = Metrics::NAMES.iter().position(|n| *n == name);
        self.rows
            .iter()
            .map(|r| j.and_then(|j| r.get(j).copied()).unwrap_or(0.0))
            .collect()
    }

    /// Grid indices with the engine running.
    fn running(&self) -> Vec<usize> {
        let rpm = self.col("Engine RPM (%)");
        (0..rpm.len()).filter(|&i| rpm[i] > RUNNING_RPM).collect()
    }
}

/// The bucket's height changing by more than this in one second, m, counts
/// as moving it ([`DIAGNOSTICS`]' `moving_share`): well above a held
/// bucket's servo jitter, well below a lift's 0.3–0.6 m/s.
pub const MOVING_HEIGHT_STEP_M: f64 = 0.1;

/// Diagnostics: how a session moves the bucket and loads the engine,
/// compared like [`FEATURES`] but not counted in the goal's shares. Issue
/// #13 §4 names the features the goal counts; these show what the averages
/// and the 90th percentile hide — where the load sits between no-load and
/// the regulator's limit, how much of the time the bucket moves, how low
/// the sweeps run and how high the lifts go (docs/SIMULATOR.md, "Read in
/// session 23").
pub const DIAGNOSTICS: [Feature; 8] = [
    f("torque_median", "N·m", "median `Engine Torque` while running"),
    f(
        "torque_p99",
        "N·m",
        "99th percentile of `Engine Torque` while running (how often the pump's regulator limit is reached)",
    ),
    f(
        "moving_share",
        "",
        "share of the running seconds in which `Bucket Height` changes by more than 0.1 m",
    ),
    f(
        "bucket_low",
        "m",
        "5th percentile of `Bucket Height` while running (how low the sweeps run)",
    ),
    f(
        "bucket_high",
        "m",
        "95th percentile of `Bucket Height` while running (how high the lifts go)",
    ),
    f(
        "early_infractions",
        "",
        "share of the unit rises of the six infraction counters (as `burstiness`) that come in the first quarter of the session's time (0.25 when they are spread evenly, whatever the session's length; undefined without rises)",
    ),
    f(
        "after_last_goal",
        "s",
        "time from the last goal to the session's end, in a session that met every goal of the default course (the final path; undefined in any other)",
    ),
    f(
        "lift_paths_ratio",
        "",
        "mean time of the default course's paths that change arc (the lifts over the poles: paths 3, 4, 6, 7 and 9) over the mean time of its paths along an arc, in a session that met every goal (undefined in any other)",
    ),
];

/// The start of a session whose share of the infractions
/// [`DIAGNOSTICS`]' `early_infractions` measures, as a fraction of the
/// session's time: a fraction, not a fixed window, so a short session is
/// not "early" for being short (evenly spread rises give this share).
pub const EARLY_FRACTION: f64 = 0.25;

/// The diagnostics of one session, in the order of [`DIAGNOSTICS`], on
/// the same 1 Hz grid as [`features`]. `has_height`: whether the session
/// records `Bucket Height` (a Vortex file need not); without it the
/// bucket's diagnostics are undefined, not zero. Errors as [`features`].
pub fn diagnostics(
    samples: &[(f64, Metrics)],
    has_height: bool,
) -> Result<SessionFeatures, FidelityError> {
    Ok(diagnostics_on(&Grid::new(samples)?, samples, has_height))
}

/// [`diagnostics`] on a session's 1 Hz grid; the goals' times from its
/// own samples (the grid may end before the last one, where a synthetic
/// session meets its last goal).
fn diagnostics_on(grid: &Grid, samples: &[(f64, Metrics)], has_height: bool) -> SessionFeatures {
    let running = grid.running();
    let torque = grid.col("Engine Torque");
    let [torque_median, torque_p99] = if running.is_empty() {
        [None, None]
    } else {
        let v: Vec<f64> = running.iter().map(|&i| torque[i]).collect();
        crate::stats::percentiles(&v, [0.5, 0.99]).map(Some)
    };
    let (mut moving_share, mut bucket_low, mut bucket_high) = (None, None, None);
    if has_height && !running.is_empty() {
        let h = grid.col("Bucket Height");
        let held: Vec<f64> = running.iter().map(|&i| h[i]).collect();
        let [low, high] = crate::stats::percentiles(&held, [0.05, 0.95]);
        (bucket_low, bucket_high) = (Some(low), Some(high));
        // Seconds whose both ends have the engine running.
        let steps: Vec<f64> = running
            .windows(2)
            .filter(|w| w[1] == w[0] + 1)
            .map(|w| (h[w[1]] - h[w[0]]).abs())
            .collect();
        if !steps.is_empty() {
            let moving = steps.iter().filter(|d| **d > MOVING_HEIGHT_STEP_M).count();
            moving_share = Some(moving as f64 / steps.len() as f64);
        }
    }
    let (times, goals): (Vec<f64>, Vec<f64>) =
        samples.iter().map(|(t, m)| (*t, m.goals_met)).unzip();
    let rises = rise_times(&grid.t, &INFRACTION_COUNTERS.map(|c| grid.col(c)));
    let (start, end) = (
        grid.t.first().copied().unwrap_or(0.0),
        grid.t.last().copied().unwrap_or(0.0),
    );
    let early_infractions = (!rises.is_empty()).then(|| {
        let until = start + EARLY_FRACTION * (end - start);
        let early = rises.iter().filter(|&&x| x <= until + 1e-9).count();
        early as f64 / rises.len() as f64
    });
    vec![
        torque_median,
        torque_p99,
        moving_share,
        bucket_low,
        bucket_high,
        early_infractions,
        after_last_goal(&times, &goals),
        lift_paths_ratio(&times, &goals),
    ]
}

/// The goal count at which a session has met every goal of the default
/// course (the start and its gates).
fn every_default_goal() -> f64 {
    (crate::sim::CourseParams::default().gates + crate::sim::course::START_GOALS) as f64
}

/// When each goal of the default course was first met (from `t`, the
/// times of the `goals` samples): entry `v − 1` is the first time the count
/// reached `v`, the start (goal 1) at the first sample. `None` unless every
/// goal was met: a count that jumps, dips or starts late is read by the
/// values it reaches, not by its rises.
fn goal_reach_times(t: &[f64], goals: &[f64]) -> Option<Vec<f64>> {
    let all = every_default_goal() as usize;
    let mut times = Vec::with_capacity(all);
    for v in 1..=all {
        let k = goals.iter().position(|&g| g >= v as f64 - 0.5)?;
        times.push(*t.get(k)?);
    }
    times[0] = *t.first()?;
    Some(times)
}

/// [`DIAGNOSTICS`]' `lift_paths_ratio` (`goals` sampled at `t`): the
/// default course's paths to the first gate of an arc after the first
/// (a lift over the poles) against the others; `None` unless every goal
/// was met.
fn lift_paths_ratio(t: &[f64], goals: &[f64]) -> Option<f64> {
    let times = goal_reach_times(t, goals)?;
    // Gate g is a lift's goal when it opens an arc other than the first;
    // its path is the span from goal g + 1 (entry g) to goal g + 2.
    let opens: Vec<usize> = crate::sim::course::DEFAULT_ARC_SIZES
        .iter()
        .scan(0, |first, n| {
            let g = *first;
            *first += n;
            Some(g)
        })
        .skip(1)
        .collect();
    let (mut lift, mut low) = (Vec::new(), Vec::new());
    for (g, w) in times.windows(2).enumerate() {
        let d = w[1] - w[0];
        if opens.contains(&g) {
            lift.push(d);
        } else {
            low.push(d);
        }
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    (!lift.is_empty() && !low.is_empty() && mean(&low) > 0.0).then(|| mean(&lift) / mean(&low))
}

/// [`DIAGNOSTICS`]' `after_last_goal`: seconds from the first sample at
/// which `goals` (sampled at `t`) reached the default course's last goal
/// to the last sample; `None` unless every goal was met.
fn after_last_goal(t: &[f64], goals: &[f64]) -> Option<f64> {
    let last = *goal_reach_times(t, goals)?.last()?;
    Some(t.last()? - last)
}

/// Every unit rise of `counters[c][k]` sampled at `t[k]`, as the time of
/// the later grid point (a counter up by 2 in one second is two rises then),
/// sorted.
fn rise_times(t: &[f64], counters: &[Vec<f64>]) -> Vec<f64> {
    let mut rises: Vec<f64> = Vec::new();
    for c in counters {
        for k in 1..c.len().min(t.len()) {
            let up = (c[k] - c[k - 1]).round();
            if up >= 1.0 {
                // Counters are small whole numbers; cap what one step can
                // add so a corrupt cell cannot allocate without bound.
                for _ in 0..(up.min(1000.0) as usize) {
                    rises.push(t[k]);
                }
            }
        }
    }
    rises.sort_by(f64::total_cmp);
    rises
}

/// The three running averages, in the order of the features.
const AVERAGES: [&str; 3] = [
    "Engine Average Power",
    "Engine Torque Average",
    "Fuel Consumption Rate Average",
];

/// Burstiness of the counters `counters[c][k]` sampled at `t[k]`: every
/// unit rise of any counter between two grid points is one rise at the
/// later point's time (a counter up by 2 in one second is two rises then);
/// the result is the fraction of rises with another rise (of any counter,
/// at the same time or another) at most [`BURST_WINDOW_S`] away. 0 with
/// fewer than two rises: nothing to burst with. Why this definition: the
/// real files show several counters rising in the same second (a pole
/// touched and felled, a restart), which a per-counter measure would miss.
pub fn burstiness(t: &[f64], counters: &[Vec<f64>]) -> f64 {
    let rises = rise_times(t, counters);
    if rises.len() < 2 {
        return 0.0;
    }
    let near = |i: usize| {
        let close = |j: usize| (rises[j] - rises[i]).abs() <= BURST_WINDOW_S + 1e-9;
        (i > 0 && close(i - 1)) || (i + 1 < rises.len() && close(i + 1))
    };
    let in_burst = (0..rises.len()).filter(|&i| near(i)).count();
    in_burst as f64 / rises.len() as f64
}

#[cfg(test)]
#[path = "features_tests.rs"]
mod tests;
