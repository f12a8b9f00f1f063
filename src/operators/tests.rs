//! Tests of the scripted operator: starts, arc restarts and the arcs' misjudgement.
use super::plan::{judge_radii, plan};
use super::*;
use crate::sim::SimConfig;

#[test]
fn a_start_behind_gates_lifts_over_them_and_a_start_beside_the_first_arc_does_not() {
    let here = Waypoint {
        phi: 0.0,
        r: 5.0,
        z: 0.1,
    };
    // The default layout: the first arc's approach beside the bucket.
    let sim = Sim::new(SimConfig::default(), 7).expect("sim");
    let mut op = ScriptedOperator::new(Style::Smooth, sim.course());
    op.advance(here, 0.01);
    let top = sim.course().tallest_pole();
    assert!(
        op.plan[..2].iter().all(|w| w.z < top),
        "{:?}",
        &op.plan[..2]
    );
    // Two arcs centred on the front: arc 0 runs from −1.5 to −0.3 rad,
    // its approach at −1.68, its gates between it and the bucket.
    let course = crate::sim::course::CourseParams {
        gates: 11,
        arcs: 2,
        arc_sizes: Vec::new(),
        heading: 0.0,
        sweep: 3.0,
        sector_gap: 0.6,
        arc_spacing: 1.5,
        ..Default::default()
    };
    let sim = Sim::new(
        SimConfig {
            course,
            ..SimConfig::default()
        },
        7,
    )
    .expect("sim");
    let mut op = ScriptedOperator::new(Style::Smooth, sim.course());
    op.advance(here, 0.01);
    let top = sim.course().tallest_pole();
    assert!(
        op.plan[..2].iter().all(|w| w.z > top),
        "{:?}",
        &op.plan[..2]
    );
}

#[test]
fn an_arc_restart_sends_the_operator_back_to_the_arcs_approach() {
    let sim = Sim::new(SimConfig::default(), 7).expect("sim");
    let course = sim.course();
    let mut op = ScriptedOperator::new(Style::Smooth, course);
    let full = plan(course, op.profile.safety_margin, PlanStart::Session, &[]);
    assert_eq!(op.plan, full);
    // The session starts low: no lift into the first arc's approach.
    assert!(full[0].z < course.gates[0].pole_height, "{:?}", full[0]);
    // Midway through the fifth arc (two gates), as the operator sees it.
    let arc = 4;
    let first = course.arc_gates(arc).start;
    op.segment = full.len() - 3;
    op.carrot = Some(full[full.len() - 3]);
    op.progress = (first + 1, 0.0);
    let mut obs = Observation::of(&sim);
    obs.next_gate = first + 1;
    let _ = op.act(&obs, 0.01);
    assert_eq!(op.segment, full.len() - 3, "no restart, no re-plan");
    // The arc restarts: the next gate is its first again.
    obs.next_gate = first;
    obs.restarts = 1.0;
    let _ = op.act(&obs, 0.01);
    let again = plan(
        course,
        op.profile.safety_margin,
        PlanStart::Restart(arc),
        &[],
    );
    // Back over the poles into the arc's approach.
    assert!(again[0].z > course.gates[first].pole_height);
    assert_eq!(op.plan, again);
    assert_eq!(op.plan[0].phi, full[full.len() - again.len()].phi);
    assert_eq!((op.segment, op.carrot), (0, None));
    // A restart is acted on once.
    let _ = op.act(&obs, 0.01);
    assert_eq!(op.plan, again);
}

#[test]
fn a_misjudging_operator_plans_off_the_gates_and_judges_again_after_a_restart() {
    let sim = Sim::new(SimConfig::default(), 7).expect("sim");
    let course = sim.course();
    let novice = SkillProfile::novice();
    assert!(novice.misjudgement > 0.0);
    let exact = plan(course, novice.safety_margin, PlanStart::Session, &[]);
    let mut op = ScriptedOperator::with_profile(novice.clone(), course, 11);
    assert_eq!(op.plan.len(), exact.len());
    assert!(op.plan.iter().zip(&exact).any(|(a, b)| a.r != b.r));
    // Seeded: the same seed judges alike, another seed otherwise.
    let same = ScriptedOperator::with_profile(novice.clone(), course, 11);
    assert_eq!(op.plan, same.plan);
    let other = ScriptedOperator::with_profile(novice.clone(), course, 12);
    assert_ne!(op.plan, other.plan);
    // The judgement stream's first draw planned the session; an arc
    // restart re-plans from that arc with its second draw.
    let mut judgement = ChaCha8Rng::seed_from_u64(11 ^ JUDGEMENT_STREAM);
    let m = novice.misjudgement;
    let first_draw = judge_radii(course, m, &mut judgement);
    let second_draw = judge_radii(course, m, &mut judgement);
    let margin = novice.safety_margin;
    assert_eq!(
        op.plan,
        plan(course, margin, PlanStart::Session, &first_draw)
    );
    let mut obs = Observation::of(&sim);
    obs.next_gate = course.arc_gates(2).start;
    obs.restarts = 1.0;
    let _ = op.act(&obs, 0.01);
    assert_eq!(
        op.plan,
        plan(course, margin, PlanStart::Restart(2), &second_draw)
    );
    assert_ne!(
        op.plan,
        plan(course, margin, PlanStart::Restart(2), &first_draw),
        "a new draw after the restart"
    );
}

/// At the style's own dial the operator for a held dial is the style's
/// operator bit for bit; at another dial its hands follow that dial's flow.
#[test]
fn an_operator_at_its_own_engine_speed_is_the_styles_operator() {
    let sim = Sim::new(SimConfig::default(), 7).expect("sim");
    let own = Style::Smooth.profile().engine_speed;
    let a = ScriptedOperator::new(Style::Smooth, sim.course());
    let b = ScriptedOperator::at_engine_speed(Style::Smooth, sim.course(), own);
    assert_eq!(format!("{a:?}"), format!("{b:?}"));
    let faster = ScriptedOperator::at_engine_speed(Style::Smooth, sim.course(), 1.5 * own);
    assert_eq!(faster.profile().speed, a.profile().speed);
    assert!((faster.pace() - 1.5 * a.pace()).abs() < 1e-12);
}
