//! The Markdown fidelity report (`docs/FIDELITY.md` by default) and its SVG
//! plots, written beside it in a folder named after it (`docs/fidelity/`):
//! one strip per feature (real sessions over the synthetic 5–95 % range)
//! and one scatter plot per relation (real and synthetic points with their
//! fitted lines).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::null::NullFeature;
use super::{
    fmt_num, Comparison, FeatureComparison, RelationComparison, DIAGNOSTICS, FEATURES, GOAL_INSIDE,
    GOAL_RELATIVE_DIFFERENCE,
};
use crate::svg::{Axis, Svg, REAL, SYNTHETIC};

/// What was compared, for the report's header.
#[derive(Debug, Clone)]
pub struct Provenance {
    /// The real file, as given on the command line.
    pub real_file: String,
    /// Synthetic operators.
    pub operators: usize,
    /// Sessions per operator.
    pub sessions: usize,
    /// Population seed.
    pub seed: u64,
    /// The command that regenerates the report.
    pub command: String,
}

/// A rendered report: the Markdown and its plots, not yet written.
#[derive(Debug, Clone)]
pub struct Report {
    /// The Markdown text.
    pub markdown: String,
    /// Folder of the plots, relative to the Markdown file.
    pub plot_dir: String,
    /// Plots: (file name, SVG text).
    pub plots: Vec<(String, String)>,
}

/// Why a report could not be written.
#[derive(Debug, thiserror::Error)]
#[error("writing {path}: {source}")]
pub struct WriteError {
    /// The file or folder.
    pub path: String,
    /// Why.
    #[source]
    pub source: std::io::Error,
}

impl Report {
    /// Write the Markdown to `path` and the plots into its plot folder
    /// (created when missing). Returns every file written.
    pub fn write(&self, path: &Path) -> Result<Vec<PathBuf>, WriteError> {
        let err = |p: &Path| {
            let path = p.display().to_string();
            move |source| WriteError { path, source }
        };
        let dir = path
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."))
            .join(&self.plot_dir);
        std::fs::create_dir_all(&dir).map_err(err(&dir))?;
        let mut written = Vec::new();
        for (name, svg) in &self.plots {
            let p = dir.join(name);
            std::fs::write(&p, svg).map_err(err(&p))?;
            written.push(p);
        }
        std::fs::write(path, &self.markdown).map_err(err(path))?;
        written.push(path.to_path_buf());
        Ok(written)
    }
}

/// The plot folder of a report at `path`: its file stem, lower case
/// (`docs/FIDELITY.md` → `fidelity`).
pub fn plot_dir(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().to_lowercase())
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "fidelity".into())
}

/// Render the report of `c` with its plots in `plot_dir`.
pub fn render(c: &Comparison, p: &Provenance, plot_dir: &str) -> Report {
    let mut plots = vec![
        ("features.svg".to_string(), strips(&c.features)),
        ("diagnostics.svg".to_string(), strips(&c.diagnostics)),
    ];
    for r in &c.relations {
        plots.push((format!("{}.svg", r.name), scatter(r)));
    }
    Report {
        markdown: markdown(c, p, plot_dir),
        plot_dir: plot_dir.into(),
        plots,
    }
}

/// The features real session `i` misses, each with its value and the
/// synthetic range: "`duration` 140 (188.6–1061)"; "—" when none.
fn outside_cell(c: &Comparison, i: usize, outside: &[&str]) -> String {
    if outside.is_empty() {
        return "—".into();
    }
    outside
        .iter()
        .filter_map(|name| c.features.iter().find(|f| f.name == *name))
        .map(|f| {
            format!(
                "`{}` {} ({}–{})",
                f.name,
                fmt_num(f.real.get(i).copied().flatten()),
                fmt_num(Some(f.synthetic_p5)),
                fmt_num(Some(f.synthetic_p95))
            )
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// The Markdown table of compared features (or diagnostics), with the
/// faithful population's share inside and the KS p-value when measured.
fn feature_table(s: &mut String, features: &[FeatureComparison], null: Option<&[NullFeature]>) {
    let (head, rule) = if null.is_some() {
        (" faithful inside | KS p |", "---|---|")
    } else {
        ("", "")
    };
    let _ = writeln!(
        s,
        "| feature | unit | real | synthetic p5 | median | p95 | real inside | KS |{head}"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|{rule}");
    for (k, f) in features.iter().enumerate() {
        let real: Vec<String> = f.real.iter().map(|v| fmt_num(*v)).collect();
        let extra = null
            .and_then(|n| n.get(k))
            .map(|n| format!(" {} | {} |", pct(n.inside), p_cell(n.ks_p_value)))
            .unwrap_or_default();
        let _ = writeln!(
            s,
            "| `{}` | {} | {} | {} | {} | {} | {} | {} |{extra}",
            f.name,
            f.unit,
            real.join(", "),
            fmt_num(Some(f.synthetic_p5)),
            fmt_num(Some(f.synthetic_median)),
            fmt_num(Some(f.synthetic_p95)),
            pct(f.real_inside),
            fmt_num(f.ks)
        );
    }
}

/// A p-value for tables, bold under 0.05.
pub(super) fn p_cell(p: Option<f64>) -> String {
    match p {
        None => "—".into(),
        Some(p) if p < 0.05 => format!("**{p:.3}**"),
        Some(p) => format!("{p:.3}"),
    }
}

pub(super) fn pct(v: f64) -> String {
    if !v.is_finite() {
        return "—".into();
    }
    format!("{:.0} %", 100.0 * v)
}

/// The features in the order the summary calls worst: fewest real sessions
/// inside, then the largest KS statistic.
pub fn worst(c: &Comparison) -> Vec<&FeatureComparison> {
    let mut v: Vec<&FeatureComparison> = c.features.iter().collect();
    v.sort_by(|a, b| {
        a.real_inside
            .total_cmp(&b.real_inside)
            .then(b.ks.unwrap_or(1.0).total_cmp(&a.ks.unwrap_or(1.0)))
    });
    v
}

fn markdown(c: &Comparison, p: &Provenance, plot_dir: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Fidelity: the synthetic population against real Vortex sessions\n"
    );
    let _ = writeln!(
        s,
        "Generated by `{}` (`make fidelity`; issue #13 §4); do not edit by hand, regenerate it. \
         Real: the {} sessions of `{}`. Synthetic: {} operators × {} session(s), \
         population seed {} ({} sessions), run in-process with today's simulator \
         and population.\n",
        p.command,
        c.real_sessions,
        p.real_file,
        p.operators,
        p.sessions,
        p.seed,
        c.synthetic_sessions
    );
    let _ = writeln!(
        s,
        "Before the engine and the population were re-calibrated against real \
         data (issue #13 §1 and §3) the same command measured 60 % of the \
         (feature, session) pairs inside the synthetic range; the README has the \
         before and after of every figure.\n"
    );
    let _ = writeln!(s, "## Summary\n");
    let _ = writeln!(
        s,
        "- Inside: **{}** of the (feature, real session) pairs lie in the synthetic \
         5–95 % range.",
        pct(c.inside)
    );
    let _ = writeln!(
        s,
        "- Goal, every real session inside on ≥ {} of the {} features: **{} of {}** \
         sessions meet it.",
        pct(GOAL_INSIDE),
        c.features.len(),
        c.sessions_meeting_goal,
        c.real_sessions
    );
    let _ = writeln!(
        s,
        "- Goal, every relation with the right sign and its slope within {}: \
         **{} of {}** relations meet it.",
        pct(GOAL_RELATIVE_DIFFERENCE),
        c.relations_meeting_goal,
        c.relations.len()
    );
    let worst: Vec<String> = worst(c)
        .iter()
        .take(6)
        .map(|f| {
            format!(
                "`{}` ({} inside, KS {})",
                f.name,
                pct(f.real_inside),
                fmt_num(f.ks)
            )
        })
        .collect();
    let _ = writeln!(s, "- Worst features: {}.", worst.join(", "));
    if let Some(n) = &c.null {
        super::null::summary(&mut s, c, n);
    }
    let _ = writeln!(s);

    let _ = writeln!(s, "## Features\n");
    let _ = writeln!(
        s,
        "Real values in file order; the synthetic percentiles are nearest-rank; \
         KS is the two-sample Kolmogorov–Smirnov statistic (0 alike … 1 apart).\n"
    );
    feature_table(
        &mut s,
        &c.features,
        c.null.as_ref().map(|n| &n.features[..]),
    );
    let _ = writeln!(
        s,
        "\n![Real sessions (red) over the synthetic sessions (blue ticks) and their \
         5–95 % range (band)]({plot_dir}/features.svg)\n"
    );
    let _ = writeln!(
        s,
        "Per real session, the share of features inside and the features \
         outside (the session's value; the synthetic 5–95 % range):\n"
    );
    let with_p = c.null.is_some();
    let _ = writeln!(
        s,
        "| session | inside | outside |{}",
        if with_p { " p |" } else { "" }
    );
    let _ = writeln!(s, "|---|---|---|{}", if with_p { "---|" } else { "" });
    for (i, x) in c.sessions.iter().enumerate() {
        let p = c
            .null
            .as_ref()
            .and_then(|n| n.sessions.get(i))
            .map(|n| format!(" {} |", p_cell(Some(n.p_value))))
            .unwrap_or_default();
        let _ = writeln!(
            s,
            "| `{}` | {} | {} |{p}",
            x.id,
            pct(x.inside),
            outside_cell(c, i, &x.outside)
        );
    }

    let _ = writeln!(s, "\n## Diagnostics\n");
    let _ = writeln!(
        s,
        "How the sessions move the bucket, load the engine and time their \
         infractions, compared as the features are but not counted in the shares \
         above (the goal counts the features issue #13 names): where the load sits \
         between no-load and the regulator's limit, how much of the time the bucket \
         moves, how low the sweeps run, how high the lifts go, and what share of the \
         infractions comes in the first quarter of a session's time.\n"
    );
    feature_table(
        &mut s,
        &c.diagnostics,
        c.null.as_ref().map(|n| &n.diagnostics[..]),
    );
    let _ = writeln!(
        s,
        "\n![Diagnostics: real sessions (red) over the synthetic sessions (blue ticks) \
         and their 5–95 % range (band)]({plot_dir}/diagnostics.svg)"
    );

    let _ = writeln!(s, "\n## Relations\n");
    let _ = writeln!(
        s,
        "Straight lines y = a + b·x fitted by least squares over sessions; \
         the difference is |b_syn − b_real| ÷ |b_real|.\n"
    );
    let _ = writeln!(
        s,
        "| relation | y vs x | real b | synthetic b | sign | difference | real a | synthetic a |{}",
        if with_p {
            " faithful: meets goal | faithful: difference p5–p95 | p |"
        } else {
            ""
        }
    );
    let _ = writeln!(
        s,
        "|---|---|---|---|---|---|---|---|{}",
        if with_p { "---|---|---|" } else { "" }
    );
    for (k, r) in c.relations.iter().enumerate() {
        let extra = c
            .null
            .as_ref()
            .and_then(|n| n.relations.get(k))
            .map(|n| {
                format!(
                    " {} | {}–{} | {} |",
                    pct(n.meets_goal),
                    pct(n.relative_difference.p5),
                    pct(n.relative_difference.p95),
                    p_cell(n.p_value)
                )
            })
            .unwrap_or_default();
        let sign = match r.sign_agrees {
            Some(true) => "right",
            Some(false) => "**wrong**",
            None => "—",
        };
        let _ = writeln!(
            s,
            "| `{}` | `{}` vs `{}` | {} | {} | {} | {} | {} | {} |{extra}",
            r.name,
            r.y,
            r.x,
            fmt_num(r.real),
            fmt_num(r.synthetic),
            sign,
            r.relative_difference.map_or("—".into(), pct),
            fmt_num(r.real_intercept),
            fmt_num(r.synthetic_intercept)
        );
    }
    let _ = writeln!(s);
    for r in &c.relations {
        let _ = writeln!(s, "![{}]({plot_dir}/{}.svg)", r.name, r.name);
    }
    if let Some(n) = &c.null {
        super::null::section(&mut s, n);
    }

    let _ = writeln!(s, "\n## Definitions\n");
    let _ = writeln!(
        s,
        "Every feature comes from one function (`src/fidelity/features.rs`) run on \
         each session resampled to 1 Hz (sample-and-hold), real and synthetic alike; \
         running means rpm > 100.\n"
    );
    for f in FEATURES.iter().chain(&DIAGNOSTICS) {
        let unit = if f.unit.is_empty() {
            String::new()
        } else {
            format!(" ({})", f.unit)
        };
        let _ = writeln!(s, "- `{}`{}: {}.", f.name, unit, f.about);
    }
    s
}

/// Row height, left label width and plot width of the strips, px.
const ROW: f64 = 30.0;
const LABEL: f64 = 200.0;
const STRIP: f64 = 520.0;

fn strips(features: &[FeatureComparison]) -> String {
    let top = 30.0;
    let width = LABEL + STRIP + 20.0;
    let mut svg = Svg::new(width, top + ROW * features.len() as f64 + 10.0);
    svg.text(
        8.0,
        18.0,
        12.0,
        "start",
        "real sessions (red) over synthetic sessions (blue ticks) and their 5–95 % range (band)",
    );
    for (k, f) in features.iter().enumerate() {
        let y = top + ROW * k as f64;
        let mid = y + ROW / 2.0;
        let values = f
            .synthetic
            .iter()
            .copied()
            .chain(f.real.iter().filter_map(|v| *v));
        let axis = Axis::fit(values, LABEL, LABEL + STRIP);
        if k % 2 == 0 {
            svg.rect(0.0, y, width, ROW, "#f4f4f4", 1.0);
        }
        svg.text(LABEL - 8.0, mid + 4.0, 11.0, "end", f.name);
        if f.synthetic_p5.is_finite() && f.synthetic_p95.is_finite() {
            let (a, b) = (axis.px(f.synthetic_p5), axis.px(f.synthetic_p95));
            svg.rect(a, y + 6.0, (b - a).max(1.5), ROW - 12.0, SYNTHETIC, 0.25);
        }
        for v in &f.synthetic {
            let x = axis.px(*v);
            svg.line((x, y + 8.0), (x, y + ROW - 8.0), SYNTHETIC, 0.6);
        }
        for v in f.real.iter().filter_map(|v| *v) {
            svg.dot(axis.px(v), mid, 3.5, REAL, 0.8);
        }
        // The data's own ends, not the padded axis's, label the strip.
        let (lo, hi) = f
            .synthetic
            .iter()
            .chain(f.real.iter().flatten())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(*v), b.max(*v))
            });
        if lo.is_finite() {
            svg.text(axis.px(lo), y + ROW - 1.0, 8.0, "start", &fmt_num(Some(lo)));
            svg.text(axis.px(hi), y + ROW - 1.0, 8.0, "end", &fmt_num(Some(hi)));
        }
    }
    svg.finish()
}

fn scatter(r: &RelationComparison) -> String {
    let (w, h, left, bottom, top, right) = (480.0, 370.0, 60.0, 40.0, 44.0, 20.0);
    let all = || r.real_points.iter().chain(&r.synthetic_points);
    let ax = Axis::fit(all().map(|p| p.0), left, w - right);
    let ay = Axis::fit(all().map(|p| p.1), h - bottom, top);
    let mut svg = Svg::new(w, h);
    svg.text(
        8.0,
        18.0,
        12.0,
        "start",
        &format!("{}: real (red) and synthetic (blue), fitted lines", r.name),
    );
    // The frame, its end values and the axis names.
    let (x0, x1) = ax.range();
    let (y0, y1) = ay.range();
    svg.line((left, h - bottom), (w - right, h - bottom), "#888888", 1.0);
    svg.line((left, h - bottom), (left, top), "#888888", 1.0);
    svg.text(left, h - bottom + 14.0, 10.0, "start", &fmt_num(Some(x0)));
    svg.text(
        w - right,
        h - bottom + 14.0,
        10.0,
        "end",
        &fmt_num(Some(x1)),
    );
    svg.text(left - 4.0, h - bottom, 10.0, "end", &fmt_num(Some(y0)));
    svg.text(left - 4.0, top + 8.0, 10.0, "end", &fmt_num(Some(y1)));
    svg.text((left + w - right) / 2.0, h - 8.0, 11.0, "middle", r.x);
    svg.text(8.0, top - 8.0, 11.0, "start", r.y);
    let mut line = |slope: Option<f64>, intercept: Option<f64>, colour: &str| {
        if let (Some(b), Some(a)) = (slope, intercept) {
            // The part of the line inside the frame: x where y is in range.
            let (mut lo, mut hi) = (x0, x1);
            if b != 0.0 {
                let (u, v) = ((y0 - a) / b, (y1 - a) / b);
                lo = lo.max(u.min(v));
                hi = hi.min(u.max(v));
            } else if !(y0..=y1).contains(&a) {
                return;
            }
            if lo < hi {
                let at = |x: f64| (ax.px(x), ay.px(a + b * x));
                svg.line(at(lo), at(hi), colour, 1.5);
            }
        }
    };
    line(r.synthetic, r.synthetic_intercept, SYNTHETIC);
    line(r.real, r.real_intercept, REAL);
    for (x, y) in &r.synthetic_points {
        svg.dot(ax.px(*x), ay.px(*y), 2.5, SYNTHETIC, 0.6);
    }
    for (x, y) in &r.real_points {
        svg.dot(ax.px(*x), ay.px(*y), 4.0, REAL, 0.85);
    }
    svg.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_plot_folder_is_named_after_the_report() {
        assert_eq!(plot_dir(Path::new("docs/FIDELITY.md")), "fidelity");
        assert_eq!(plot_dir(Path::new("/tmp/x/run-2.md")), "run-2");
    }
}
