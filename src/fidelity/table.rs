//! The comparison as the plain table `excaval fidelity` prints.

use super::{Comparison, FeatureComparison, GOAL_INSIDE, GOAL_RELATIVE_DIFFERENCE};

/// A number for tables: `—` when undefined, a whole number as one,
/// otherwise 4 significant digits at most.
pub fn fmt_num(v: Option<f64>) -> String {
    match v {
        None => "—".into(),
        Some(v) if !v.is_finite() => "—".into(),
        // Counts and whole settings print as whole numbers.
        Some(v) if v.fract() == 0.0 && v.abs() < 1e9 => format!("{v:.0}"),
        Some(v) => {
            let digits = (3 - v.abs().log10().floor() as i32).clamp(0, 4) as usize;
            format!("{v:.digits$}")
        }
    }
}

impl Comparison {
    /// The human table the command prints.
    pub fn table(&self) -> String {
        use std::fmt::Write as _;
        let mut out = String::new();
        let _ = writeln!(
            out,
            "{:<24} {:>9} {:>9} {:>9} {:>7} {:>6}  real values",
            "feature", "unit", "syn p5", "syn p95", "inside", "KS"
        );
        rows(&mut out, &self.features);
        let _ = writeln!(out, "\n{:<26} {:>7}  outside", "real session", "inside");
        for x in &self.sessions {
            let _ = writeln!(
                out,
                "{:<26} {:>6.0}%  {}",
                x.id,
                100.0 * x.inside,
                if x.outside.is_empty() {
                    "—".to_string()
                } else {
                    x.outside.join(", ")
                }
            );
        }
        let _ = writeln!(
            out,
            "\n{:<28} {:>10} {:>10} {:>5} {:>9}",
            "relation (slope)", "real", "synthetic", "sign", "rel diff"
        );
        for r in &self.relations {
            let sign = match r.sign_agrees {
                Some(true) => "ok",
                Some(false) => "WRONG",
                None => "—",
            };
            let _ = writeln!(
                out,
                "{:<28} {:>10} {:>10} {:>5} {:>9}",
                r.name,
                fmt_num(r.real),
                fmt_num(r.synthetic),
                sign,
                r.relative_difference
                    .map_or("—".into(), |d| format!("{:.0}%", 100.0 * d))
            );
        }
        let _ = writeln!(out, "\ndiagnostics (not counted in the goal)");
        rows(&mut out, &self.diagnostics);
        let _ = writeln!(
            out,
            "\ninside {:.1}% of (feature, session) pairs; {} of {} real sessions inside on ≥ {:.0}% of the features; {} of {} relations with the right sign and within {:.0}%",
            100.0 * self.inside,
            self.sessions_meeting_goal,
            self.real_sessions,
            100.0 * GOAL_INSIDE,
            self.relations_meeting_goal,
            self.relations.len(),
            100.0 * GOAL_RELATIVE_DIFFERENCE
        );
        if let Some(n) = &self.null {
            let _ = writeln!(
                out,
                "a faithful population ({} draws of {} held-out operators): inside {:.1}–{:.1}%; sessions meeting {}–{} (all in {:.1}% of draws); all relations in {:.1}% of draws",
                n.draws,
                n.held_out,
                100.0 * n.inside.p5,
                100.0 * n.inside.p95,
                fmt_num(Some(n.sessions_meeting_goal.p5)),
                fmt_num(Some(n.sessions_meeting_goal.p95)),
                100.0 * n.all_sessions_meet_goal,
                100.0 * n.all_relations_meet_goal
            );
            let far: Vec<String> = n
                .features
                .iter()
                .chain(&n.diagnostics)
                .filter_map(|f| {
                    f.ks_p_value
                        .filter(|p| *p < 0.05)
                        .map(|p| format!("{} (p {p:.3})", f.name))
                })
                .chain(n.relations.iter().filter_map(|r| {
                    r.p_value
                        .filter(|p| *p < 0.05)
                        .map(|p| format!("{} (p {p:.3})", r.name))
                }))
                .collect();
            let _ = writeln!(
                out,
                "farther than a faithful population (p < 0.05): {}",
                if far.is_empty() {
                    "none".into()
                } else {
                    far.join(", ")
                }
            );
        }
        out
    }
}

/// One line per compared feature.
fn rows(out: &mut String, features: &[FeatureComparison]) {
    use std::fmt::Write as _;
    for f in features {
        let real: Vec<String> = f.real.iter().map(|v| fmt_num(*v)).collect();
        let _ = writeln!(
            out,
            "{:<24} {:>9} {:>9} {:>9} {:>6.0}% {:>6}  {}",
            f.name,
            f.unit,
            fmt_num(Some(f.synthetic_p5)),
            fmt_num(Some(f.synthetic_p95)),
            100.0 * f.real_inside,
            fmt_num(f.ks),
            real.join(" ")
        );
    }
}
