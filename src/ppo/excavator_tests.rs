//! Tests of the excavator environment: its starts along the course.
use super::*;

fn along(share: f64) -> ExcavatorEnv {
    let config = ExcavatorConfig {
        goal_rule: GoalRule::Gates,
        max_steps: 5,
        start_along: share,
        ..ExcavatorConfig::default()
    };
    ExcavatorEnv::new(config, None).expect("environment")
}

#[test]
fn starts_along_the_course_follow_the_experts_drive_and_the_reset_seed() {
    let mut env = along(1.0);
    let first = env.reset(0).expect("reset");
    let gates = env.sim().course().gates.len();
    // The expert drove the whole course: a start every 5 s of it, the
    // last one past the course's second-to-last gate.
    assert!(env.starts.len() > 20, "{} starts", env.starts.len());
    let last = env.starts.last().map(|s| s.sim.clone());
    let mut probe = env.sim().clone();
    probe.restore(&last.expect("a start"));
    assert!(probe.next_gate() >= gates - 1, "{}", probe.next_gate());
    // Each seed draws its start: the same seed the same state bit for
    // bit, different seeds different places along the course.
    let mut next_gates = std::collections::BTreeSet::new();
    for seed in 0..24 {
        env.reset(seed).expect("reset");
        next_gates.insert(env.sim().next_gate());
    }
    assert!(next_gates.len() >= 4, "{next_gates:?}");
    assert_eq!(env.reset(0).expect("reset"), first);
    // Off (the paper's), every episode starts at the beginning.
    let mut paper = along(0.0);
    let begin = paper.reset(0).expect("reset");
    for seed in 0..8 {
        assert_eq!(paper.reset(seed).expect("reset"), begin);
        assert_eq!(paper.sim().next_gate(), 0);
    }
    assert_eq!(paper.starts.len(), 1, "no expert drive when off");
}

#[test]
fn shared_starts_are_the_ones_each_environment_would_build_bit_for_bit() {
    let mut own = along(0.5);
    let (mut first, mut second) = (along(0.5), along(0.5));
    first.share_starts([&mut second]).expect("share");
    assert!(Arc::ptr_eq(&first.starts, &second.starts), "one copy");
    let mut other = along(0.0);
    first.share_starts([&mut other]).expect("share");
    assert_eq!(other.starts.len(), 0, "other settings build their own");
    let mut along = 0;
    for seed in 0..6 {
        let a = own.reset(seed).expect("reset");
        let b = second.reset(seed).expect("reset");
        assert_eq!(a, b, "seed {seed}");
        along += usize::from(own.sim().next_gate() > 0);
        let step = [0.3, -0.5, 0.8, -0.2];
        let (ta, tb) = (own.step(&step), second.step(&step));
        assert_eq!(ta.expect("step"), tb.expect("step"), "seed {seed}");
    }
    assert_eq!(own.starts.len(), second.starts.len());
    assert!(along > 0, "some seeds start along the course");
}

#[test]
fn evaluation_starts_at_the_beginning_whatever_the_policy_trained_from() {
    let config = along(1.0).config().clone();
    let mut env = along(1.0);
    let mut passed_at_start = 0;
    for seed in 0..4 {
        env.reset(seed).expect("reset");
        passed_at_start += env.gates_passed();
    }
    assert!(
        passed_at_start > 0,
        "the training starts are along the course"
    );
    let reports = super::super::eval::episodes(
        None,
        &config,
        None,
        super::super::eval::Acting::Random,
        4,
        0,
    )
    .expect("episodes");
    for r in reports {
        assert_eq!(r.gates_passed, 0.0);
        assert!(r.time <= 0.5 + 1e-9, "{}", r.time);
    }
}
