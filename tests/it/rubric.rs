//! The rubric's per-step deltas: the fixtures of `tests/data/rubric/`
//! through the importer's comparison and `excaval rubric-check`, the
//! simulator's live score against the same stream, and (where the
//! workplace has it) every step of the real Vortex sessions.

use excaval::rubric::{Rubric, RubricState};
use excaval::sim::{Setpoints, SimConfig};
use excaval::vortex::{self, rubric_check, Layout};

use super::common::{excaval, succeeded};

const RULES: &str = include_str!("../data/rubric/rules.csv");
const UNJUDGED: &str = include_str!("../data/rubric/unjudged.csv");
const PATH_RULE: &str = "Average score per path";

fn checks(text: &str) -> Vec<rubric_check::SessionCheck> {
    let read = vortex::read(text, "t.csv", Some(Layout::Wide)).expect("reads");
    rubric_check::check_sessions(&read.sessions, &Rubric::arc_swipe())
}

#[test]
fn every_fixture_step_agrees_through_the_importers_comparison() {
    let all = checks(RULES);
    assert_eq!(all.len(), 5);
    for c in &all {
        assert_eq!(c.agreeing, c.steps, "{c:?}");
        assert_eq!(c.recomputed, c.file_total, "{}", c.session);
    }
}

#[test]
fn a_deduction_only_an_unjudged_rule_explains_is_named_and_counted_apart() {
    let all = checks(UNJUDGED);
    let by = |id: &str| all.iter().find(|c| c.session == id).expect(id);
    let p = by("path-unrecorded");
    assert!(p.not_judged.iter().any(|m| m == PATH_RULE));
    assert!(p.mismatches.is_empty());
    let times: Vec<f64> = p.unexplained.iter().map(|u| u.time).collect();
    assert_eq!(times, [11.0, 21.0]);
    assert!(p.unexplained.iter().all(|u| u.rules == [PATH_RULE]));
    assert_eq!(p.unexplained_points(), -30.0);
    // At the floor the difference fits several unjudged rules: all named;
    // charging it keeps the later steps in step with the file.
    let f = by("floored-unrecorded");
    assert!(f.mismatches.is_empty(), "{f:?}");
    assert_eq!(f.unexplained.len(), 3);
    let last = &f.unexplained[2];
    assert_eq!((last.file, last.rubric), (-4.0, 0.0));
    assert!(last.rules.len() > 1 && last.rules.iter().any(|r| r == PATH_RULE));
    assert_eq!(f.agreeing, 6);
    // A deduction the file does not make is a mismatch, explained by nothing.
    let r = by("refund");
    assert_eq!(r.mismatches.len(), 1);
    assert!(r.mismatches[0].rules.is_empty());
}

#[test]
fn rubric_check_passes_on_agreeing_files_and_fails_on_a_mismatch() {
    let ok = excaval(&["rubric-check", "tests/data/rubric/rules.csv", "--json"]);
    succeeded(&ok);
    let v: serde_json::Value = serde_json::from_slice(&ok.stdout).expect("json");
    assert_eq!(v.as_array().map(Vec::len), Some(5));
    assert_eq!(v[2]["session"], "time-rule");
    assert_eq!(v[2]["agreeing"], 17);
    let bad = excaval(&["rubric-check", "tests/data/rubric/unjudged.csv"]);
    assert!(!bad.status.success());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(err.contains("1 steps disagree"), "{err}");
    let text = String::from_utf8_lossy(&bad.stdout);
    assert!(text.contains("MISMATCH at time step 1"), "{text}");
}

/// Guards the one scoring path: every step's `Score delta` of a simulator
/// session is what a fresh rubric stream gives its metrics, and a session
/// past 300 s loses 10 points 1 s after 300, 330, 360 and 390 s, no more.
#[test]
fn the_simulators_score_delta_is_the_rubric_streams_at_every_step() {
    let config = SimConfig {
        max_exercise_time: 430.0,
        ..SimConfig::default()
    };
    let mut sim = excaval::Sim::new(config, 3).expect("sim");
    let rubric = Rubric::arc_swipe();
    let mut stream = RubricState::new(&rubric);
    let mut fired = Vec::new();
    loop {
        let o = sim.step(&Setpoints::default());
        let m = o.metrics.clone();
        let mut d = stream.step(&rubric, o.time, |k| m.get(k));
        if o.done {
            d = d.merge(stream.finish(&rubric, o.time));
        }
        assert_eq!(m.score_delta, d.delta, "step {}", o.step);
        assert_eq!(m.score, d.total, "step {}", o.step);
        if d.delta != 0.0 {
            fired.push((o.time, d.delta));
        }
        if o.done {
            break;
        }
    }
    let dt = SimConfig::default().dt;
    let want = [301.0, 331.0, 361.0, 391.0];
    assert_eq!(fired.len(), want.len(), "{fired:?}");
    for ((t, d), w) in fired.iter().zip(want) {
        // The first step whose time 1 s earlier is past the threshold.
        assert!((t - (w + dt)).abs() < 1e-6, "{fired:?}");
        assert_eq!(*d, -10.0);
    }
    assert_eq!(sim.assessment().total, -40.0);
}

/// The real Vortex sessions (workplace reference data, never copied here):
/// every step's delta is the rubric's, except where the file lacks
/// `Average score per path` — 7 steps, 63 points, in 5 sessions, each one
/// sample after a path completed. Skipped where the file is absent.
#[test]
fn every_step_of_the_shared_vortex_sessions_agrees_but_the_path_rule_it_cannot_judge() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../shared/vortex/sessions_wide.csv"
    );
    let Ok(text) = std::fs::read_to_string(path) else {
        eprintln!("note: {path} is absent; the real-session comparison is skipped");
        return;
    };
    let all = checks(&text);
    assert_eq!(all.len(), 8);
    let mut unexplained = Vec::new();
    for c in &all {
        assert!(c.mismatches.is_empty(), "{}: {:?}", c.session, c.mismatches);
        assert!(c.not_judged.iter().any(|m| m == PATH_RULE));
        assert_eq!(c.agreeing + c.unexplained.len(), c.steps, "{}", c.session);
        for u in &c.unexplained {
            assert!(
                u.rules.iter().any(|r| r == PATH_RULE),
                "{}: {u:?}",
                c.session
            );
        }
        if !c.unexplained.is_empty() {
            unexplained.push((&c.session[..8], c.unexplained.len(), c.unexplained_points()));
        }
    }
    assert_eq!(
        unexplained,
        [
            ("5f298dab", 1, -10.0),
            ("5f16fba5", 2, -20.0),
            ("5f0f357e", 1, -10.0),
            ("5efceb35", 2, -20.0),
            // −10 floored to −3 at −100.
            ("5f0f4991", 1, -3.0),
        ]
    );
    // The time rule fires at 302, 332, 362 and 392 s in the 1,411-s session.
    let long = vortex::read(&text, path, Some(Layout::Wide)).expect("reads");
    let s = long
        .sessions
        .iter()
        .find(|s| s.id.starts_with("5f0f19c6"))
        .expect("session");
    let times: Vec<f64> = s
        .replay(&Rubric::arc_swipe())
        .iter()
        .filter(|d| d.fired.iter().any(|f| f.metric == "Exercise Time"))
        .map(|d| d.time)
        .collect();
    assert_eq!(times, [302.0, 332.0, 362.0, 392.0]);
}

/// One expert rule everywhere (issue #14 §1): the cases the pipeline's
/// pytest evaluates with its own rule, evaluated by the rubric's.
#[test]
fn the_expert_rule_agrees_with_the_pipelines_on_the_shared_cases() {
    let text = include_str!("../data/expert_rule.json");
    let v: serde_json::Value = serde_json::from_str(text).expect("json");
    let rubric = Rubric::arc_swipe();
    let cases = v["cases"].as_array().expect("cases");
    assert!(cases.len() >= 8);
    for c in cases {
        let completed = c["completed"].as_bool().expect("completed");
        let total = c["rubric"].as_f64().expect("rubric");
        let expert = c["expert"].as_bool().expect("expert");
        assert_eq!(rubric.is_expert_session(completed, total), expert, "{c}");
    }
    // The manifest the models ship with records the same rule.
    let rule = rubric.expert_rule();
    assert!(rule.requires_completion);
    assert_eq!(rule.expert_above, -25.0);
}
