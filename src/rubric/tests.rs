//! The rubric's rules, step by step, on the fixtures of `tests/data/rubric/`
//! (written for excaval; see its README) and on snapshots.

use super::*;
use std::collections::HashMap;

/// Wide-layout fixtures: each row's `Current trainee score at that time`
/// is the delta the rubric must give at that time step.
const RULES: &str = include_str!("../../tests/data/rubric/rules.csv");

const SCORE: &str = "Current trainee score at that time";

/// A fixture session: `(time step, metrics)` rows and the expected deltas.
struct Fixture {
    rows: Vec<(f64, HashMap<String, f64>)>,
    deltas: Vec<f64>,
}

/// The sessions of a fixture file by id. Empty cells are unrecorded
/// metrics (left out of the row).
fn fixtures(text: &str) -> HashMap<String, Fixture> {
    let mut rdr = csv::Reader::from_reader(text.as_bytes());
    let names: Vec<String> = rdr
        .headers()
        .expect("header")
        .iter()
        .map(String::from)
        .collect();
    let mut out: HashMap<String, Fixture> = HashMap::new();
    for rec in rdr.records() {
        let rec = rec.expect("row");
        let mut metrics = HashMap::new();
        for (name, cell) in names.iter().zip(rec.iter()).skip(2) {
            if !cell.is_empty() {
                metrics.insert(name.clone(), cell.parse::<f64>().expect("number"));
            }
        }
        let time: f64 = rec[1].parse().expect("time step");
        let delta = metrics.remove(SCORE).expect("score delta");
        let f = out.entry(rec[0].to_string()).or_insert(Fixture {
            rows: Vec::new(),
            deltas: Vec::new(),
        });
        f.rows.push((time, metrics));
        f.deltas.push(delta);
    }
    out
}

/// The rubric's per-step deltas for fixture session `id`, checked against
/// the fixture's; returns the replay.
fn replay_matches(id: &str) -> Vec<StepDelta> {
    let all = fixtures(RULES);
    let f = all
        .get(id)
        .unwrap_or_else(|| panic!("no fixture session {id}"));
    let rubric = Rubric::arc_swipe();
    let steps = rubric.replay(
        f.rows
            .iter()
            .map(|(t, m)| (*t, move |k: &str| m.get(k).copied())),
    );
    let got: Vec<f64> = steps.iter().map(|s| s.delta).collect();
    assert_eq!(got, f.deltas, "{id}: per-step deltas");
    let total: f64 = f.deltas.iter().sum();
    assert_eq!(steps.last().map(|s| s.total), Some(total), "{id}: total");
    steps
}

fn fired_at(steps: &[StepDelta], time: f64) -> Vec<(&str, f64)> {
    steps
        .iter()
        .find(|s| s.time == time)
        .map(|s| {
            s.fired
                .iter()
                .map(|d| (d.metric.as_str(), d.points))
                .collect()
        })
        .unwrap_or_default()
}

#[test]
fn a_rising_counter_costs_each_of_its_first_four_occurrences_in_the_step_it_rises() {
    let steps = replay_matches("counter-rise");
    assert_eq!(fired_at(&steps, 1.0), [("Number of poles touched", -2.0)]);
    // The fifth touch costs nothing; equipment collisions have no rule.
    assert!(fired_at(&steps, 5.0).is_empty());
    assert!(fired_at(&steps, 7.0).is_empty());
}

#[test]
fn several_counters_rising_in_one_second_give_one_combined_delta() {
    let steps = replay_matches("burst");
    assert_eq!(steps[1].delta, -9.0);
    assert_eq!(steps[3].delta, -21.0);
    assert_eq!(
        fired_at(&steps, 3.0),
        [
            ("Number of poles touched", -2.0),
            ("Number of poles that fell over", -10.0),
            ("Number of tennis balls knocked over by operator", -4.0),
            ("Collisions with environment", -5.0),
        ]
    );
}

#[test]
fn the_time_rule_fires_at_302_332_362_392_and_not_a_fifth_time() {
    let steps = replay_matches("time-rule");
    let fired: Vec<f64> = steps
        .iter()
        .filter(|s| s.delta != 0.0)
        .map(|s| s.time)
        .collect();
    assert_eq!(fired, [302.0, 332.0, 362.0, 392.0]);
    assert_eq!(fired_at(&steps, 302.0), [("Exercise Time", -10.0)]);
}

#[test]
fn the_total_is_floored_at_minus_100_and_rules_past_it_change_nothing() {
    let steps = replay_matches("floor");
    assert_eq!(steps[2].delta, -95.0);
    assert_eq!(steps[2].fired[0].points, -100.0);
    // Past the floor a rule still fires, the delta is 0.
    assert_eq!(steps[3].fired.len(), 1);
    assert_eq!(steps[3].delta, 0.0);
    assert_eq!(steps[4].total, -100.0);
}

#[test]
fn path_score_thresholds_cost_once_each_one_second_after_the_path() {
    let steps = replay_matches("path-score");
    assert_eq!(fired_at(&steps, 11.0), [("Average score per path", -10.0)]);
    assert_eq!(fired_at(&steps, 21.0), [("Average score per path", -20.0)]);
    // Back above 90 refunds nothing; below 50 all five are spent.
    assert!(fired_at(&steps, 31.0).is_empty());
    assert_eq!(steps.last().map(|s| s.total), Some(-50.0));
}

#[test]
fn a_snapshot_assessment_is_the_streams() {
    let score = |pairs: &[(&str, f64)]| {
        let m: HashMap<&str, f64> = pairs.iter().copied().collect();
        Rubric::arc_swipe().assess(|k| m.get(k).copied())
    };
    assert_eq!(score(&[("Number of poles touched", 9.0)]).total, -8.0);
    assert_eq!(score(&[("Average score per path", 75.0)]).total, -20.0);
    assert_eq!(score(&[("Average score per path", 0.0)]).total, 0.0);
    assert_eq!(score(&[("Exercise Time", 300.0)]).total, 0.0);
    assert_eq!(score(&[("Exercise Time", 300.5)]).total, -10.0);
    assert_eq!(score(&[("Exercise Time", 1000.0)]).total, -40.0);
    let a = score(&[
        ("Safety violation human contact", 1.0),
        ("Number of poles that fell over", 4.0),
    ]);
    assert_eq!(a.total, -100.0);
    assert_eq!(a.breakdown.len(), 2);
    assert_eq!(score(&[("Number of poles touched", f64::NAN)]).total, 0.0);
}

#[test]
fn a_charge_to_an_unjudged_rule_moves_the_total_and_the_floor_with_it() {
    let rubric = Rubric::arc_swipe();
    let mut s = rubric.start();
    s.step(&rubric, 0.0, |k| {
        (k == "Number of poles fell over").then_some(0.0)
    });
    assert_eq!(
        s.charge(&rubric, "Average score per path", -97.0),
        Some(-97.0)
    );
    let d = s.step(&rubric, 1.0, |k| {
        (k == "Number of poles that fell over").then_some(1.0)
    });
    assert_eq!((d.delta, d.total), (-3.0, -100.0));
    assert_eq!(s.charge(&rubric, "No such metric", -1.0), None);
    assert_eq!(s.charge(&rubric, "Average score per path", 5.0), None);
    let a = s.assessment(&rubric);
    assert_eq!(a.breakdown[1].metric, "Average score per path");
}

#[test]
fn embedded_rubric_loads_with_the_repeating_time_rule() {
    let r = Rubric::arc_swipe();
    assert_eq!(r.floor, -100.0);
    assert_eq!(r.counter.len(), 12);
    assert!(r.above.is_empty());
    let t = &r.repeating[0];
    assert_eq!(
        (t.start, t.every, t.max_occurrences, t.points, t.lag),
        (300.0, 30.0, 4, 10.0, 1.0)
    );
}

#[test]
fn bad_rubric_files_are_errors() {
    assert!(Rubric::from_toml("name = 1", "t").is_err());
    let head = "name='x'\nfloor=-100.0\nexpert_above=-25.0\n";
    let bad = format!("{head}[[counter]]\nmetric='m'\nkey='k'\npoints=-1.0\nmax_occurrences=1\n");
    assert!(matches!(
        Rubric::from_toml(&bad, "t"),
        Err(RubricError::Invalid { .. })
    ));
    let rep = |every: &str, max: u32, lag: &str| {
        format!("{head}[[repeating]]\nmetric='t'\nkey='k'\nstart=300.0\nevery={every}\nmax_occurrences={max}\npoints=10.0\nlag={lag}\n")
    };
    assert!(Rubric::from_toml(&rep("30.0", 4, "1.0"), "t").is_ok());
    for bad in [
        rep("0.0", 4, "1.0"),
        rep("30.0", 0, "1.0"),
        rep("30.0", 4, "-1.0"),
    ] {
        let e = Rubric::from_toml(&bad, "t").expect_err(&bad);
        assert!(e.to_string().contains("rule for `t`"), "{e}");
    }
    // The old two-threshold reading's fields on a repeating rule are caught.
    let typo =
        format!("{head}[[repeating]]\nmetric='t'\nkey='k'\nthresholds=[300.0]\npoints=10.0\n");
    assert!(matches!(
        Rubric::from_toml(&typo, "t"),
        Err(RubricError::Parse { .. })
    ));
}

#[test]
fn a_path_completed_on_the_last_step_still_costs_at_the_sessions_end() {
    let rubric = Rubric::arc_swipe();
    let rows = [(0.0, 0.0), (5.0, 85.0)];
    let steps = rubric.replay(rows.iter().map(|(t, avg)| {
        (*t, move |k: &str| {
            (k == "Average score per path").then_some(*avg)
        })
    }));
    assert_eq!(steps[1].delta, -10.0);
    // Finishing twice changes nothing.
    let mut s = rubric.start();
    for (t, avg) in rows {
        s.step(&rubric, t, |k| {
            (k == "Average score per path").then_some(avg)
        });
    }
    assert_eq!(s.finish(&rubric, 5.0).delta, -10.0);
    assert_eq!(s.finish(&rubric, 5.0).delta, 0.0);
}
