//! Each infraction from a scripted setpoint sequence, on a one-gate course
//! (gate straight ahead at r = 6.5 m: inner pole 0 at (5, 0), outer pole 1 at
//! (8, 0), both 2 m tall with a ball on top).

use crate::common::{
    drive_to, hold, joint_targets, metric, one_gate_config, COUNTERS, ONE_GATE_START_SWING,
};
use excaval::sim::kinematics::solve_boom_stick;
use excaval::sim::{ExerciseEvent, Infraction, SimEvent};
use excaval::{Setpoints, Sim};
use nalgebra::Vector2;

/// How long the tap keeps pushing after first contact, s.
const TAP_SECONDS: f64 = 0.3;

fn infraction_events(sim: &Sim, kind: Infraction) -> usize {
    sim.output()
        .events
        .iter()
        .filter(|e| matches!(e, SimEvent::Infraction { infraction, .. } if *infraction == kind))
        .count()
}

/// Step with `sp` until `stop` holds or `seconds` pass; counts `kind` events.
fn step_until(
    sim: &mut Sim,
    sp: Setpoints,
    seconds: f64,
    kind: Infraction,
    stop: impl Fn(&Sim) -> bool,
) -> usize {
    let mut n = 0;
    for _ in 0..(seconds * 60.0) as usize {
        sim.step(&sp);
        n += infraction_events(sim, kind);
        if stop(sim) {
            break;
        }
    }
    n
}

/// Lift clear of the poles where the machine starts, swing to `phi`, and
/// lower the teeth to radius `r`, height `z`.
fn place(sim: &mut Sim, phi: f64, r: f64, z: f64) {
    drive_to(
        sim,
        &joint_targets(ONE_GATE_START_SWING, 5.8, 3.0),
        0.6,
        4.0,
    );
    drive_to(sim, &joint_targets(phi, 5.8, 3.0), 0.6, 5.0);
    drive_to(sim, &joint_targets(phi, r, z), 0.6, 5.0);
    hold(sim, Setpoints::default(), 1.0);
}

fn sim() -> Sim {
    Sim::new(one_gate_config(), 1).expect("sim")
}

#[test]
fn driving_into_a_pole_counts_one_touch_per_contact_episode() {
    let mut sim = sim();
    place(&mut sim, 0.5, 5.0, 0.35);
    assert_eq!(metric(&sim, "Number of poles touched"), 0.0);
    for episode in 1..=2 {
        // Creep toward pole 0 until the bucket touches it, keep contact a
        // moment, then back off and wait.
        let touched = |s: &Sim| s.output().metrics.poles_touched >= f64::from(episode);
        let n = step_until(
            &mut sim,
            Setpoints::new([-0.09, 0.0, 0.0, 0.0]),
            20.0,
            Infraction::PoleTouched,
            touched,
        );
        assert_eq!(n, 1, "episode {episode}");
        let n = step_until(
            &mut sim,
            Setpoints::new([-0.09, 0.0, 0.0, 0.0]),
            0.2,
            Infraction::PoleTouched,
            |_| false,
        );
        assert_eq!(n, 0, "still the same contact");
        let n = step_until(
            &mut sim,
            Setpoints::new([0.3, 0.0, 0.0, 0.0]),
            2.0,
            Infraction::PoleTouched,
            |_| false,
        );
        assert_eq!(n, 0, "backing off is no new touch");
        hold(&mut sim, Setpoints::default(), 2.0);
    }
    assert_eq!(metric(&sim, "Number of poles touched"), 2.0);
    assert_eq!(metric(&sim, "Number of poles that fell over"), 0.0);
}

/// Guards `fail_at_pole_touches`: the touch that reaches the limit ends
/// the session on its own step, as a failed exercise, and nothing before
/// it moved (the same steps as without the limit).
#[test]
fn the_pole_touch_that_reaches_the_limit_fails_the_exercise_on_its_step() {
    let config = excaval::SimConfig {
        fail_at_pole_touches: 2,
        ..one_gate_config()
    };
    let mut limited = Sim::new(config, 1).expect("sim");
    let mut free = sim();
    for s in [&mut limited, &mut free] {
        place(s, 0.5, 5.0, 0.35);
    }
    let push = Setpoints::new([-0.09, 0.0, 0.0, 0.0]);
    let back = Setpoints::new([0.3, 0.0, 0.0, 0.0]);
    let mut script: Vec<Setpoints> = Vec::new();
    for _ in 0..2 {
        script.extend(std::iter::repeat_n(push, 20 * 60));
        script.extend(std::iter::repeat_n(back, 2 * 60));
    }
    let mut ended = None;
    for sp in &script {
        let (a, b) = (limited.step(sp).clone(), free.step(sp).clone());
        assert_eq!(a.metrics.poles_touched, b.metrics.poles_touched);
        if a.done {
            ended = Some(a);
            break;
        }
        assert!(
            a.metrics.poles_touched < 2.0,
            "a second touch without the end"
        );
    }
    let last = ended.expect("the second touch ends the session");
    assert_eq!(last.metrics.poles_touched, 2.0);
    assert!(last.events.contains(&SimEvent::Ended {
        reason: excaval::sim::EndReason::Failed
    }));
    // Without the limit the same touch ends nothing.
    assert!(!free.output().done);
}

#[test]
fn pushing_a_pole_over_counts_the_fall_and_its_ball() {
    let mut sim = sim();
    place(&mut sim, 0.5, 5.0, 0.35);
    let fell = step_until(
        &mut sim,
        Setpoints::new([-0.35, 0.0, 0.0, 0.0]),
        12.0,
        Infraction::PoleFell,
        |s| s.output().metrics.poles_fell >= 1.0,
    );
    assert_eq!(fell, 1);
    hold(&mut sim, Setpoints::default(), 3.0);
    assert_eq!(metric(&sim, "Number of poles that fell over"), 1.0);
    assert_eq!(
        metric(&sim, "Number of tennis balls knocked over by operator"),
        1.0
    );
    assert!(metric(&sim, "Number of poles touched") >= 1.0);
}

#[test]
fn tapping_a_pole_top_knocks_its_ball_without_felling_the_pole() {
    let mut sim = sim();
    // Bucket spanning the pole top and its ball.
    place(&mut sim, 0.5, 5.0, 1.6);
    let touched = step_until(
        &mut sim,
        Setpoints::new([-0.25, 0.0, 0.0, 0.0]),
        10.0,
        Infraction::PoleTouched,
        |s| s.output().metrics.poles_touched >= 1.0,
    );
    assert_eq!(touched, 1);
    // A brief tap, then back off at once.
    let mut knocked = step_until(
        &mut sim,
        Setpoints::new([-0.25, 0.0, 0.0, 0.0]),
        TAP_SECONDS,
        Infraction::BallKnocked,
        |_| false,
    );
    for _ in 0..(4 * 60) {
        sim.step(&Setpoints::new([0.6, 0.0, 0.0, 0.0]));
        knocked += infraction_events(&sim, Infraction::BallKnocked);
    }
    hold(&mut sim, Setpoints::default(), 3.0);
    assert_eq!(knocked, 1, "tip {:?}", sim.output().tip);
    assert_eq!(
        metric(&sim, "Number of tennis balls knocked over by operator"),
        1.0
    );
    assert_eq!(metric(&sim, "Number of poles that fell over"), 0.0);
}

#[test]
fn curling_the_bucket_into_the_tracks_is_an_equipment_collision() {
    let mut sim = sim();
    // Swung 0.6 rad so a track lies under the arm; bucket pivot low in front.
    let phi = 0.6;
    drive_to(
        &mut sim,
        &joint_targets(ONE_GATE_START_SWING, 5.8, 3.0),
        0.6,
        4.0,
    );
    drive_to(&mut sim, &joint_targets(phi, 5.8, 3.0), 0.6, 5.0);
    let (boom, stick) = solve_boom_stick(Vector2::new(3.7, 2.8)).expect("reachable");
    drive_to(&mut sim, &[phi, boom, stick, 0.5], 0.6, 5.0);
    assert_eq!(
        metric(&sim, "Number of equipment collisions"),
        0.0,
        "clear of the machine"
    );
    // Curl the bucket back toward the machine and bring it down.
    let (boom, stick) = solve_boom_stick(Vector2::new(3.7, 1.1)).expect("reachable");
    let mut n = 0;
    for _ in 0..(8 * 60) {
        let sp = crate::common::toward(&sim, &[phi, boom, stick, -1.9], 0.5);
        sim.step(&sp);
        n += infraction_events(&sim, Infraction::EquipmentCollision);
    }
    assert_eq!(n, 1, "tip {:?}", sim.output().tip);
    assert_eq!(metric(&sim, "Number of equipment collisions"), 1.0);
    // Pressing on is the same collision.
    let n = step_until(
        &mut sim,
        Setpoints::new([0.0, 0.0, 0.0, -0.4]),
        1.0,
        Infraction::EquipmentCollision,
        |_| false,
    );
    assert_eq!(n, 0);
}

#[test]
fn striking_the_ground_is_an_environment_collision_resting_on_it_is_not() {
    let mut sim = sim();
    // Behind the machine, away from the course.
    let phi = -2.5;
    drive_to(
        &mut sim,
        &joint_targets(ONE_GATE_START_SWING, 5.8, 3.0),
        0.6,
        4.0,
    );
    drive_to(&mut sim, &joint_targets(phi, 6.5, 1.0), 0.6, 8.0);
    // Lower gently until the teeth touch, then let go.
    step_until(
        &mut sim,
        Setpoints::new([0.0, -0.075, 0.0, 0.0]),
        30.0,
        Infraction::EnvironmentCollision,
        |s| s.output().metrics.bucket_height < 0.01,
    );
    hold(&mut sim, Setpoints::default(), 2.0);
    assert_eq!(
        metric(&sim, "Collisions with environment"),
        0.0,
        "a gentle touch is no collision"
    );
    // Up 1 m, then slam the boom down.
    drive_to(&mut sim, &joint_targets(phi, 6.5, 1.0), 0.6, 5.0);
    let n = step_until(
        &mut sim,
        Setpoints::new([0.0, -1.0, 0.0, 0.0]),
        5.0,
        Infraction::EnvironmentCollision,
        |_| false,
    );
    assert_eq!(n, 1, "one strike, however long it presses");
    assert_eq!(metric(&sim, "Collisions with environment"), 1.0);
}

#[test]
fn a_clean_pass_through_a_gate_counts_a_goal_and_nothing_else() {
    let mut sim = sim();
    // To the gate's approach low, as a trainee drives the first path (no
    // pole stands between): `place`'s lift over the poles would be out of
    // the first path's range, which ends at the pole tops.
    drive_to(
        &mut sim,
        &joint_targets(ONE_GATE_START_SWING, 6.0, 1.0),
        0.6,
        4.0,
    );
    drive_to(&mut sim, &joint_targets(-0.4, 6.5, 1.0), 0.6, 5.0);
    hold(&mut sim, Setpoints::default(), 1.0);
    let mut passed = Vec::new();
    for _ in 0..(12 * 60) {
        let sp = crate::common::toward(&sim, &joint_targets(0.4, 6.5, 1.0), 0.5);
        for e in &sim.step(&sp).events {
            if let SimEvent::Exercise {
                event: ExerciseEvent::GatePassed { gate },
            } = e
            {
                passed.push(*gate);
            }
        }
        if sim.output().done {
            break;
        }
    }
    assert_eq!(passed, vec![0]);
    // The start (goal 1, as Vortex counts it) and the gate.
    assert_eq!(metric(&sim, "Exercise Number of goals met"), 2.0);
    for c in COUNTERS {
        assert_eq!(metric(&sim, c), 0.0, "{c}");
    }
    assert!(
        sim.output().done,
        "a one-gate course is complete after its gate"
    );
    assert_eq!(metric(&sim, "Current trainee score at that time"), 0.0);
}
