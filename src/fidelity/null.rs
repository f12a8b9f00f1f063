//! What a faithful population would score: the comparison's figures when
//! the "real" sessions are themselves drawn from the synthetic population.
//!
//! Issue #13's goals are shares of a 5–95 % range, and a range that holds
//! 90 % of a population leaves a tenth of that population's own sessions
//! outside. With 8 real sessions and 22 features, a population that matched
//! the real operators exactly would still leave some sessions outside on
//! more than a tenth of the features, and would fit a relation's slope to
//! 8 points only roughly. This reference measures those figures for our
//! population as it is, with its features' real correlations and ties: in
//! each draw `n` synthetic operators (as many as there are real sessions)
//! are held out, one session of each plays the real side, and the
//! remaining operators' sessions are the synthetic side ([`super::compare`]
//! as for the real file). A held-out operator is never on the synthetic
//! side, as a real trainee is new to our population. The reference's
//! synthetic side is smaller than the real comparison's (the held-out
//! operators are missing from it), so its ranges are a little wider apart
//! in rank; with 40 operators that is 32 against 40.

use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use std::fmt::Write as _;

use super::report::pct;
use super::{compare, fmt_num, Comparison, FidelityError, Measured};
use crate::stats::percentiles;

/// How many draws and from which seed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NullConfig {
    /// Draws (each one comparison); 1,000 gives p-values to 0.001.
    pub draws: usize,
    /// Seed of the draws.
    pub seed: u64,
}

/// A figure's 5th percentile, median and 95th percentile over the draws.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Spread {
    /// 5th percentile (nearest rank).
    pub p5: f64,
    /// Median.
    pub median: f64,
    /// 95th percentile (nearest rank).
    pub p95: f64,
}

impl Spread {
    /// Undefined (NaN, `null` in JSON) when there are no values.
    fn of(v: &[f64]) -> Self {
        if v.is_empty() {
            return Self {
                p5: f64::NAN,
                median: f64::NAN,
                p95: f64::NAN,
            };
        }
        let [p5, median, p95] = percentiles(v, [0.05, 0.5, 0.95]);
        Self { p5, median, p95 }
    }
}

/// One feature (or diagnostic) under the faithful population.
#[derive(Debug, Clone, Serialize)]
pub struct NullFeature {
    /// Feature name.
    pub name: &'static str,
    /// Mean over the draws of the share of held-out sessions inside the
    /// range: the `real_inside` a faithful population would have.
    pub inside: f64,
    /// 95th percentile over the draws of the KS statistic (NaN, `null`,
    /// when no draw has one).
    pub ks_p95: f64,
    /// Share of the draws whose KS statistic is at least the real one's,
    /// (1 + count) ÷ (1 + draws): the chance a faithful population would
    /// look this far from the real sessions (`null`: no real KS).
    pub ks_p_value: Option<f64>,
}

/// One real session under the faithful population.
#[derive(Debug, Clone, Serialize)]
pub struct NullSession {
    /// Session id.
    pub id: String,
    /// Features outside the range for this real session.
    pub outside: usize,
    /// Share of the held-out sessions (over every draw) with at least as
    /// many features outside, (1 + count) ÷ (1 + held-out sessions).
    pub p_value: f64,
}

/// One relation under the faithful population.
#[derive(Debug, Clone, Serialize)]
pub struct NullRelation {
    /// Relation name.
    pub name: &'static str,
    /// Share of the draws meeting the goal (right sign, slope within
    /// [`super::GOAL_RELATIVE_DIFFERENCE`]).
    pub meets_goal: f64,
    /// Share of the draws with a defined slope whose slope has the wrong
    /// sign.
    pub wrong_sign: f64,
    /// The slopes' relative difference over the draws with the right sign.
    pub relative_difference: Spread,
    /// Share of the draws with a defined slope at least as far as the real
    /// file (a wrong sign counting as farthest), (1 + count) ÷ (1 + such
    /// draws) (`null`: no real slope).
    pub p_value: Option<f64>,
}

/// The whole reference (`"null"` in `excaval fidelity --json`).
#[derive(Debug, Clone, Serialize)]
pub struct NullReference {
    /// Draws made.
    pub draws: usize,
    /// Seed of the draws.
    pub seed: u64,
    /// Sessions held out per draw (the real file's count).
    pub held_out: usize,
    /// Synthetic sessions on the synthetic side of each draw (fewest).
    pub reference_sessions: usize,
    /// The share of (feature, session) pairs inside, over the draws.
    pub inside: Spread,
    /// `sessions_meeting_goal` over the draws.
    pub sessions_meeting_goal: Spread,
    /// Share of the draws in which every held-out session meets the goal.
    pub all_sessions_meet_goal: f64,
    /// Share of the draws in which every relation meets its goal.
    pub all_relations_meet_goal: f64,
    /// Every feature, in the comparison's order.
    pub features: Vec<NullFeature>,
    /// Every diagnostic, in the comparison's order.
    pub diagnostics: Vec<NullFeature>,
    /// Every relation, in the comparison's order.
    pub relations: Vec<NullRelation>,
    /// Every real session, in file order.
    pub sessions: Vec<NullSession>,
}

/// Hold out `n` of the distinct `groups` (one session each) and keep every
/// session of the others: (held-out session indices, reference indices).
fn split(
    groups: &[usize],
    distinct: &[usize],
    n: usize,
    rng: &mut ChaCha8Rng,
) -> (Vec<usize>, Vec<usize>) {
    let mut order = distinct.to_vec();
    order.shuffle(rng);
    let held_groups = &order[..n];
    let held = held_groups
        .iter()
        .map(|g| {
            let members: Vec<usize> = (0..groups.len()).filter(|&i| groups[i] == *g).collect();
            members[rng.random_range(0..members.len())]
        })
        .collect();
    let reference = (0..groups.len())
        .filter(|&i| !held_groups.contains(&groups[i]))
        .collect();
    (held, reference)
}

fn p_value(count: usize, of: usize) -> f64 {
    (1 + count) as f64 / (1 + of) as f64
}

/// The faithful-population reference for `real` (the comparison of the
/// real file, whose session count and figures it is read against) from
/// `synthetic`, whose session `i` belongs to operator `groups[i]`.
/// Errors when there are no more distinct operators than real sessions
/// (none would be left for the synthetic side) or `groups` does not match.
pub fn null_reference(
    real: &Comparison,
    synthetic: &[Measured],
    groups: &[usize],
    config: NullConfig,
) -> Result<NullReference, FidelityError> {
    let n = real.real_sessions;
    let mut distinct = groups.to_vec();
    distinct.sort_unstable();
    distinct.dedup();
    if config.draws == 0 {
        return Err(FidelityError::NoDraws);
    }
    if groups.len() != synthetic.len() || distinct.len() <= n {
        return Err(FidelityError::TooFewOperators {
            operators: distinct.len(),
            real: n,
        });
    }
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let mut draws: Vec<Comparison> = Vec::with_capacity(config.draws);
    for _ in 0..config.draws {
        let (held, reference) = split(groups, &distinct, n, &mut rng);
        let pick = |idx: &[usize]| {
            idx.iter()
                .map(|&i| synthetic[i].clone())
                .collect::<Vec<_>>()
        };
        draws.push(compare(&pick(&held), &pick(&reference))?);
    }
    let share = |f: &dyn Fn(&Comparison) -> bool| {
        draws.iter().filter(|d| f(d)).count() as f64 / draws.len() as f64
    };
    let spread =
        |f: &dyn Fn(&Comparison) -> f64| Spread::of(&draws.iter().map(f).collect::<Vec<_>>());
    let list = |pick: fn(&Comparison) -> &Vec<super::FeatureComparison>| -> Vec<NullFeature> {
        pick(real)
            .iter()
            .enumerate()
            .map(|(k, f)| {
                let ks: Vec<f64> = draws.iter().filter_map(|d| pick(d)[k].ks).collect();
                NullFeature {
                    name: f.name,
                    inside: draws.iter().map(|d| pick(d)[k].real_inside).sum::<f64>()
                        / draws.len() as f64,
                    ks_p95: Spread::of(&ks).p95,
                    ks_p_value: f
                        .ks
                        .map(|r| p_value(ks.iter().filter(|&&x| x >= r).count(), ks.len())),
                }
            })
            .collect()
    };
    // Every held-out session's count of features outside, pooled.
    let held_outside: Vec<usize> = draws
        .iter()
        .flat_map(|d| d.sessions.iter().map(|s| s.outside.len()))
        .collect();
    Ok(NullReference {
        draws: config.draws,
        seed: config.seed,
        held_out: n,
        reference_sessions: draws
            .iter()
            .map(|d| d.synthetic_sessions)
            .min()
            .unwrap_or(0),
        inside: spread(&|d| d.inside),
        sessions_meeting_goal: spread(&|d| d.sessions_meeting_goal as f64),
        all_sessions_meet_goal: share(&|d| d.sessions_meeting_goal == n),
        all_relations_meet_goal: share(&|d| d.relations_meeting_goal == d.relations.len()),
        features: list(|c| &c.features),
        diagnostics: list(|c| &c.diagnostics),
        relations: real
            .relations
            .iter()
            .enumerate()
            .map(|(k, r)| {
                let agreeing: Vec<f64> = draws
                    .iter()
                    .filter(|d| d.relations[k].sign_agrees == Some(true))
                    .filter_map(|d| d.relations[k].relative_difference)
                    .collect();
                // Only draws whose held-out slope is defined compare (all 8
                // held-out sessions at one dial leave the dial's slope
                // undefined).
                let defined = draws
                    .iter()
                    .filter(|d| d.relations[k].sign_agrees.is_some())
                    .count();
                let wrong = draws
                    .iter()
                    .filter(|d| d.relations[k].sign_agrees == Some(false))
                    .count();
                NullRelation {
                    name: r.name,
                    meets_goal: share(&|d| d.relations[k].meets_goal()),
                    wrong_sign: if defined == 0 {
                        f64::NAN
                    } else {
                        wrong as f64 / defined as f64
                    },
                    relative_difference: Spread::of(&agreeing),
                    // A wrong sign is as far as a slope can be: it counts
                    // as at least as far as any real difference.
                    p_value: match (r.sign_agrees, r.relative_difference) {
                        (Some(true), Some(x)) => {
                            let far = agreeing.iter().filter(|&&v| v >= x).count();
                            Some(p_value(far + wrong, defined))
                        }
                        (Some(false), _) => Some(p_value(wrong, defined)),
                        _ => None,
                    },
                }
            })
            .collect(),
        sessions: real
            .sessions
            .iter()
            .map(|s| NullSession {
                id: s.id.clone(),
                outside: s.outside.len(),
                p_value: p_value(
                    held_outside
                        .iter()
                        .filter(|&&k| k >= s.outside.len())
                        .count(),
                    held_outside.len(),
                ),
            })
            .collect(),
    })
}

// The report's wording of the reference (`report` renders the rest).

/// The summary's lines on the faithful population, and the features it
/// says are farther from the real sessions than such a population would be.
pub(super) fn summary(s: &mut String, c: &Comparison, n: &NullReference) {
    let _ = writeln!(
        s,
        "- A faithful population (the same figures with the real side drawn \
         from our own population, {} draws; below) scores inside {}–{} (median \
         {}), meets the sessions' goal with {}–{} of {} sessions (median {}) and \
         all {} of them in **{}** of the draws, and all {} relations in **{}** \
         of the draws: the goals' figures alone cannot tell a faithful \
         population from a wrong one.",
        n.draws,
        pct(n.inside.p5),
        pct(n.inside.p95),
        pct(n.inside.median),
        fmt_num(Some(n.sessions_meeting_goal.p5)),
        fmt_num(Some(n.sessions_meeting_goal.p95)),
        n.held_out,
        fmt_num(Some(n.sessions_meeting_goal.median)),
        n.held_out,
        pct(n.all_sessions_meet_goal),
        c.relations.len(),
        pct(n.all_relations_meet_goal)
    );
    let mut far: Vec<(&str, f64)> = n
        .features
        .iter()
        .chain(&n.diagnostics)
        .filter_map(|f| f.ks_p_value.filter(|p| *p < 0.05).map(|p| (f.name, p)))
        .chain(
            n.relations
                .iter()
                .filter_map(|r| r.p_value.filter(|p| *p < 0.05).map(|p| (r.name, p))),
        )
        .collect();
    far.sort_by(|a, b| a.1.total_cmp(&b.1));
    let tests = n.features.len() + n.diagnostics.len() + n.relations.len();
    let listed: Vec<String> = far
        .iter()
        .map(|(name, p)| format!("`{name}` (p {p:.3})"))
        .collect();
    let _ = writeln!(
        s,
        "- Farther from the real sessions than a faithful population would be \
         (p < 0.05; of {tests} features, diagnostics and relations about {:.1} would \
         be by chance): {}.",
        0.05 * tests as f64,
        if listed.is_empty() {
            "none".to_string()
        } else {
            listed.join(", ")
        }
    );
}

/// The section that says how the faithful population is drawn.
pub(super) fn section(s: &mut String, n: &NullReference) {
    let _ = writeln!(s, "\n## What a faithful population would score\n");
    let _ = writeln!(
        s,
        "A 5–95 % range leaves a tenth of its own population outside, and a \
         slope fitted to {held} points is only roughly the population's. So the \
         report draws {draws} times (seed {seed}) {held} of our synthetic \
         operators, one session each, to play the real side, and compares them \
         with the other operators' sessions (at least {refs}) exactly as the real \
         file is compared (`src/fidelity/null.rs`). A held-out operator is never \
         on the synthetic side, as a real trainee is new to our population. \
         \"Faithful inside\" is the mean share of held-out sessions inside a \
         feature's range; a feature's KS p is the share of draws whose KS \
         statistic is at least the real one's; a session's p is the share of \
         held-out sessions with at least as many features outside; a relation's \
         p is the share of draws whose slope is at least as far from the \
         synthetic one (a wrong sign the farthest). A small p says the real \
         sessions differ from our population by more than {held} sessions of it \
         would; a large one says the difference is within what {held} sessions \
         show by chance, not that there is none.",
        held = n.held_out,
        draws = n.draws,
        seed = n.seed,
        refs = n.reference_sessions,
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fidelity::{DIAGNOSTICS, FEATURES};

    /// Operator `g`'s session `j`: every feature drawn alike for everyone
    /// (a faithful population), from a seeded stream.
    fn population(operators: usize, sessions: usize, seed: u64) -> (Vec<Measured>, Vec<usize>) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut out = Vec::new();
        let mut groups = Vec::new();
        for g in 0..operators {
            for j in 0..sessions {
                let mut v = |_| Some(rng.random::<f64>());
                out.push(Measured {
                    id: format!("op{g}-s{j}"),
                    features: (0..FEATURES.len()).map(&mut v).collect(),
                    diagnostics: (0..DIAGNOSTICS.len()).map(&mut v).collect(),
                });
                groups.push(g);
            }
        }
        (out, groups)
    }

    /// A faithful comparison: `real` sessions drawn alike against a
    /// population of `operators` × `sessions`, with its operator groups.
    fn faithful(
        operators: usize,
        sessions: usize,
        real: usize,
    ) -> (Comparison, Vec<Measured>, Vec<usize>) {
        let (syn, groups) = population(operators, sessions, 1);
        let (real, _) = population(real, 1, 2);
        let c = compare(&real, &syn).expect("compares");
        (c, syn, groups)
    }

    const CONFIG: NullConfig = NullConfig {
        draws: 300,
        seed: 3,
    };

    #[test]
    fn held_out_operators_are_never_on_the_synthetic_side() {
        let groups = [0, 0, 1, 1, 2, 2, 3, 3, 4, 4];
        let distinct = [0, 1, 2, 3, 4];
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for _ in 0..50 {
            let (held, reference) = split(&groups, &distinct, 2, &mut rng);
            assert_eq!((held.len(), reference.len()), (2, 6));
            assert_ne!(groups[held[0]], groups[held[1]]);
            for h in &held {
                assert!(reference.iter().all(|r| groups[*r] != groups[*h]));
            }
        }
    }

    #[test]
    fn a_faithful_population_scores_near_the_range_s_nine_tenths() {
        let (c, syn, groups) = faithful(40, 3, 8);
        let null = null_reference(&c, &syn, &groups, CONFIG).expect("reference");
        assert_eq!(
            (null.draws, null.held_out, null.reference_sessions),
            (300, 8, 96)
        );
        // Nearest-rank 5–95 % of 96 values holds ≈ 90 % of new ones.
        assert!(
            (0.85..0.95).contains(&null.inside.median),
            "{:?}",
            null.inside
        );
        assert!(null
            .features
            .iter()
            .all(|f| (0.8..0.98).contains(&f.inside)));
        // 22 features each outside a tenth of the time: all 8 sessions
        // inside on ≥ 90 % of them is rare, not the rule.
        assert!(
            null.all_sessions_meet_goal < 0.2,
            "{}",
            null.all_sessions_meet_goal
        );
        // A real side drawn alike is not far from the synthetic one.
        let median_p = percentiles(
            &null
                .features
                .iter()
                .filter_map(|f| f.ks_p_value)
                .collect::<Vec<_>>(),
            [0.5],
        )[0];
        assert!(median_p > 0.1, "{median_p}");
        assert_eq!(null.sessions.len(), 8);
    }

    #[test]
    fn a_far_real_side_gets_the_smallest_p_values() {
        let (syn, groups) = population(12, 2, 1);
        let (mut real, _) = population(3, 1, 2);
        for s in &mut real {
            s.features = vec![Some(5.0); FEATURES.len()];
        }
        let c = compare(&real, &syn).expect("compares");
        let null = null_reference(&c, &syn, &groups, CONFIG).expect("reference");
        // KS 1 (no overlap) happens by chance to 3 held-out sessions of
        // uniform values against 18 only rarely (< 0.1 % of the draws).
        for f in &null.features {
            assert!(f.ks_p_value.is_some_and(|p| p < 0.02), "{f:?}");
        }
        assert!(null.sessions.iter().all(|s| s.outside == FEATURES.len()));
        assert!(
            null.sessions.iter().all(|s| s.p_value < 0.01),
            "{:?}",
            null.sessions
        );
    }

    #[test]
    fn the_draws_repeat_for_a_seed_and_need_operators_left_over() {
        let (c, syn, groups) = faithful(10, 2, 4);
        let a = null_reference(&c, &syn, &groups, CONFIG).expect("a");
        let b = null_reference(&c, &syn, &groups, CONFIG).expect("b");
        assert_eq!(
            serde_json::to_string(&a).expect("json"),
            serde_json::to_string(&b).expect("json")
        );
        let few = &groups[..8]; // 4 operators for 4 real sessions
        let e = null_reference(&c, &syn[..8], few, CONFIG).expect_err("too few");
        assert!(
            matches!(
                e,
                FidelityError::TooFewOperators {
                    operators: 4,
                    real: 4
                }
            ),
            "{e}"
        );
        let zero = NullConfig { draws: 0, seed: 1 };
        let e = null_reference(&c, &syn, &groups, zero).expect_err("no draws");
        assert!(matches!(e, FidelityError::NoDraws), "{e}");
    }
}
