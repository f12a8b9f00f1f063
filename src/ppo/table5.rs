//! The paper's Table 5 reproduced: a policy per reward mode and seed, each
//! evaluated on sampled episodes, with the mean and a 95 % interval over
//! seeds per column, beside the paper's figures and the expert ranges, and
//! the learning curves as an SVG plot.

use std::path::PathBuf;

use serde::Serialize;

use super::eval::{episodes, summarise, Acting, EvalSummary};
use super::excavator::{ExcavatorConfig, RewardMode};
use super::run::{run, Start, TrainConfig};
use super::train::Hyper;
use super::PpoError;
use crate::score::Scorer;
use crate::svg::{Axis, Svg};

/// The four modes in the paper's column order.
pub const MODES: [RewardMode; 4] = [
    RewardMode::Task,
    RewardMode::Dynamic,
    RewardMode::Safety,
    RewardMode::DynamicSafety,
];

/// The paper's Table 5: torque %, power %, fuel (its "%"; Vortex's
/// `Fuel Consumption Rate Average`, L/h), total infractions per mode, in
/// [`MODES`] order.
pub const PAPER: [[f64; 4]; 4] = [
    [51.73, 26.77, 5.77, 35.0],
    [45.61, 22.63, 5.01, 18.0],
    [51.28, 26.84, 5.71, 0.0],
    [46.44, 23.72, 5.12, 1.0],
];

/// The paper's expert ranges for torque and power (%), fuel (its "%": L/h
/// as Vortex records it), and its expert infractions.
pub const EXPERT: [&str; 4] = ["24–34", "10–20", "3–5", "0"];
/// [`EXPERT`]'s three ranges as numbers: torque %, power %, fuel L/h.
pub const EXPERT_RANGES: [(f64, f64); 3] = [(24.0, 34.0), (10.0, 20.0), (3.0, 5.0)];

/// A Table 5 run's settings.
#[derive(Debug, Clone)]
pub struct Table5Config {
    /// Modes to train.
    pub modes: Vec<RewardMode>,
    /// Seeds per mode (1…).
    pub seeds: usize,
    /// Environment steps per policy.
    pub steps: u64,
    /// Sampled evaluation episodes per policy.
    pub episodes: usize,
    /// The environment (its `reward` is set per mode).
    pub env: ExcavatorConfig,
    /// PPO's hyperparameters.
    pub hyper: Hyper,
    /// Threads stepping the environments.
    pub threads: usize,
    /// Where each run's folder goes (`<mode>-seed<k>`).
    pub runs: PathBuf,
    /// SHA-256 of the scorer's manifest.
    pub scorer_fingerprint: Option<String>,
}

/// One mode's results.
#[derive(Debug, Clone, Serialize)]
pub struct ModeResult {
    /// The mode.
    pub mode: RewardMode,
    /// Each seed's evaluation.
    pub seeds: Vec<EvalSummary>,
    /// Each seed's learning curve: (environment steps, episodic return).
    pub curves: Vec<Vec<(u64, f64)>>,
}

/// Train and evaluate every mode × seed; `progress(done, total)`.
pub fn run_table5(
    c: &Table5Config,
    scorer: &Scorer,
    mut progress: impl FnMut(usize, usize),
) -> Result<Vec<ModeResult>, PpoError> {
    let total = c.modes.len() * c.seeds;
    let mut out = Vec::new();
    for (m, &mode) in c.modes.iter().enumerate() {
        let env = ExcavatorConfig {
            reward: mode,
            ..c.env.clone()
        };
        let mut result = ModeResult {
            mode,
            seeds: Vec::new(),
            curves: Vec::new(),
        };
        for seed in 1..=c.seeds as u64 {
            let config = TrainConfig {
                env: env.clone(),
                hyper: c.hyper.clone(),
                seed,
                total_steps: c.steps,
                threads: c.threads,
                out: c
                    .runs
                    .join(format!("{}-seed{seed}", mode.name().replace('+', "-"))),
                checkpoint_every: 10,
                scorer_fingerprint: c.scorer_fingerprint.clone(),
            };
            let outcome = run(&config, Start::Fresh, Some(scorer), |_, _| {})?;
            let policy = outcome.learner.policy();
            let reports = episodes(
                Some(&policy),
                &env,
                Some(scorer),
                Acting::Sampled,
                c.episodes,
                1_000 * seed,
            )?;
            result.seeds.push(summarise(&reports));
            result.curves.push(
                outcome
                    .logs
                    .iter()
                    .filter_map(|l| l.episodic_return.map(|r| (l.global_step, r)))
                    .collect(),
            );
            progress(m * c.seeds + seed as usize, total);
        }
        out.push(result);
    }
    Ok(out)
}

/// Two-sided 97.5 % Student t quantiles for 1…30 degrees of freedom.
const T975: [f64; 30] = [
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
    2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
    2.052, 2.048, 2.045, 2.042,
];

/// Mean and the half-width of its 95 % t-interval (`None` for one value).
pub fn mean_ci(v: &[f64]) -> (f64, Option<f64>) {
    let n = v.len();
    let mean = v.iter().sum::<f64>() / n.max(1) as f64;
    if n < 2 {
        return (mean, None);
    }
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    let t = T975.get(n - 2).copied().unwrap_or(1.96);
    (mean, Some(t * (var / n as f64).sqrt()))
}

fn cell(v: &[f64], digits: usize) -> String {
    match mean_ci(v) {
        (m, Some(h)) => format!("{m:.digits$} ± {h:.digits$}"),
        (m, None) => format!("{m:.digits$}"),
    }
}

/// The report: the table side by side with the paper's, per-column notes,
/// the curves plot, the command and its wall time.
pub fn markdown(
    results: &[ModeResult],
    c: &Table5Config,
    command: &str,
    wall_s: f64,
    plot: &str,
) -> String {
    let mut s = String::from("# Table 5: policies trained with the learned reward\n\n");
    s.push_str(&format!(
        "Generated by `{command}` in {:.0} s ({} modes × {} seeds × {} steps, {} sampled evaluation episodes per policy, observation `{}`, learned reward `{}`, dial {} rpm, episodes of {} actions at 10 Hz); do not edit by hand, regenerate it. Each cell: mean ± the half-width of a 95 % t-interval over seeds; in brackets the paper's figure.\n\n",
        wall_s,
        c.modes.len(),
        c.seeds,
        c.steps,
        c.episodes,
        c.env.observation.name(),
        c.env.learned.name(),
        c.env.engine_speed,
        c.env.max_steps,
    ));
    if let Some(f) = &c.scorer_fingerprint {
        s.push_str(&format!(
            "Scorer: `models/manifest.json` with SHA-256 `{f}` (a test fails when the committed scorer is another: regenerate this table then).\n\n"
        ));
    }
    s.push_str("| | Expert (paper) | ");
    s.push_str(
        &results
            .iter()
            .map(|r| r.mode.name())
            .collect::<Vec<_>>()
            .join(" | "),
    );
    s.push_str(" |\n|---|---|");
    s.push_str(&"---|".repeat(results.len()));
    s.push('\n');
    type Col = fn(&EvalSummary) -> f64;
    // The policy's goals are the course's gates (the start is not one);
    // the environment runs the default course.
    let goals_row = format!(
        "Goals reached (of {})",
        crate::sim::course::CourseParams::default().gates
    );
    let rows: [(&str, Col, usize, Option<usize>); 9] = [
        ("Avg. torque (%)", |e| e.torque_avg, 2, Some(0)),
        ("Avg. power (%)", |e| e.power_avg, 2, Some(1)),
        (
            "Avg. fuel consumption (L/h; the paper's \"%\")",
            |e| e.fuel_avg,
            2,
            Some(2),
        ),
        ("Total infractions", |e| e.infractions_total, 1, Some(3)),
        (goals_row.as_str(), |e| e.goals, 2, None),
        ("Rubric score", |e| e.rubric, 1, None),
        (
            "Learned dynamic score",
            |e| e.dynamic_score.unwrap_or(f64::NAN),
            1,
            None,
        ),
        (
            "Learned safety score",
            |e| e.safety_score.unwrap_or(f64::NAN),
            1,
            None,
        ),
        ("Task return (Σ R_G)", |e| e.returns[0], 1, None),
    ];
    for (name, f, digits, paper) in rows {
        s.push_str(&format!("| {name} | {} |", paper.map_or("", |k| EXPERT[k])));
        for r in results {
            let v: Vec<f64> = r.seeds.iter().map(f).collect();
            let ours = cell(&v, digits);
            let theirs = match (paper, MODES.iter().position(|m| *m == r.mode)) {
                (Some(k), Some(m)) => format!(" [{}]", PAPER[m][k]),
                _ => String::new(),
            };
            s.push_str(&format!(" {ours}{theirs} |"));
        }
        s.push('\n');
    }
    s.push_str(&format!("\n![Learning curves: episodic return against environment steps, mean over seeds]({plot})\n"));
    s
}

/// The learning curves: mean episodic return over seeds against steps, one
/// line per mode.
pub fn curves_svg(results: &[ModeResult]) -> String {
    const COLOURS: [&str; 4] = ["#5080b0", "#c03020", "#30a050", "#a050c0"];
    let (w, h) = (640.0, 360.0);
    let mut svg = Svg::new(w, h);
    let mean_curves: Vec<Vec<(f64, f64)>> = results
        .iter()
        .map(|r| {
            let n = r.curves.iter().map(Vec::len).min().unwrap_or(0);
            (0..n)
                .map(|i| {
                    let x = r.curves[0][i].0 as f64;
                    let y = r.curves.iter().map(|c| c[i].1).sum::<f64>() / r.curves.len() as f64;
                    (x, y)
                })
                .collect()
        })
        .collect();
    let xs = Axis::fit(mean_curves.iter().flatten().map(|p| p.0), 60.0, w - 20.0);
    let ys = Axis::fit(mean_curves.iter().flatten().map(|p| p.1), h - 40.0, 20.0);
    svg.line((60.0, h - 40.0), (w - 20.0, h - 40.0), "#000000", 1.0);
    svg.line((60.0, h - 40.0), (60.0, 20.0), "#000000", 1.0);
    // Label the data's own extremes (the axes are padded around them).
    let extreme = |f: fn(&(f64, f64)) -> f64, max: bool| {
        let v = mean_curves.iter().flatten().map(f);
        if max {
            v.fold(f64::NEG_INFINITY, f64::max)
        } else {
            v.fold(f64::INFINITY, f64::min)
        }
    };
    let (x0, x1) = (extreme(|p| p.0, false), extreme(|p| p.0, true));
    let (y0, y1) = (extreme(|p| p.1, false), extreme(|p| p.1, true));
    if x0.is_finite() && y0.is_finite() {
        svg.text(xs.px(x0), h - 22.0, 11.0, "start", &format!("{x0:.0}"));
        svg.text(xs.px(x1), h - 22.0, 11.0, "end", &format!("{x1:.0} steps"));
        svg.text(55.0, ys.px(y0), 11.0, "end", &format!("{y0:.0}"));
        svg.text(55.0, ys.px(y1), 11.0, "end", &format!("{y1:.0}"));
    }
    svg.text(w / 2.0, h - 8.0, 11.0, "middle", "environment steps");
    svg.text(12.0, h / 2.0, 11.0, "start", "return");
    for (k, (r, c)) in results.iter().zip(&mean_curves).enumerate() {
        let colour = COLOURS[k % COLOURS.len()];
        for pair in c.windows(2) {
            svg.line(
                (xs.px(pair[0].0), ys.px(pair[0].1)),
                (xs.px(pair[1].0), ys.px(pair[1].1)),
                colour,
                2.0,
            );
        }
        svg.text(w - 30.0, 40.0 + 16.0 * k as f64, 12.0, "end", r.mode.name());
        svg.rect(w - 26.0, 31.0 + 16.0 * k as f64, 10.0, 10.0, colour, 1.0);
    }
    svg.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_expert_ranges_as_numbers_are_the_ones_the_table_prints() {
        for (k, (lo, hi)) in EXPERT_RANGES.iter().enumerate() {
            assert_eq!(format!("{lo}–{hi}"), EXPERT[k]);
        }
    }

    #[test]
    fn the_interval_is_students_for_small_samples() {
        let (m, h) = mean_ci(&[1.0, 2.0, 3.0]);
        assert_eq!(m, 2.0);
        // s = 1, n = 3, t(2) = 4.303.
        assert!((h.expect("interval") - 4.303 / 3f64.sqrt()).abs() < 1e-9);
        assert_eq!(mean_ci(&[5.0]), (5.0, None));
    }
}
