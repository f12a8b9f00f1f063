//! Reach gates in the exercise (docs/SIMULATOR.md, "Reach gates"): passed
//! by moving the bucket out (or in) across the gate's circle between its
//! poles; the same rules of miss, skip and path range as a swing gate's,
//! read along the gate's line.

use super::*;
use crate::sim::course::{CourseParams, GateKind};

fn course() -> Course {
    Course::generate(&CourseParams::round_with_reach_gates(), 3).expect("valid")
}

/// The teeth moved in a straight line (world) from `a` to `b`, polar
/// `[phi, r, z]`, in `n` steps of 0.05 s.
fn line(p: &mut Progress, c: &Course, a: [f64; 3], b: [f64; 3], n: usize) -> Vec<ExerciseEvent> {
    let cart = |q: [f64; 3]| [q[1] * q[0].cos(), q[1] * q[0].sin(), q[2]];
    let (a, b) = (cart(a), cart(b));
    let mut ev = Vec::new();
    for k in 0..=n {
        let f = k as f64 / n as f64;
        let tip: [f64; 3] = std::array::from_fn(|i| a[i] + f * (b[i] - a[i]));
        p.update(c, &tip, 0.05, &mut ev);
    }
    ev
}

/// Gate 0 passed along its arc, 1 m up; the teeth just past its plane.
fn past_gate_0(p: &mut Progress, c: &Course) -> [f64; 3] {
    let g = &c.gates[0];
    let dir = c.arc_direction[0];
    let end = [g.angle + dir * 0.02, g.radius, 1.0];
    line(p, c, [g.angle - dir * 0.3, g.radius, 1.0], end, 200);
    assert_eq!(p.next_gate, 1);
    end
}

fn passed(ev: &[ExerciseEvent]) -> Vec<usize> {
    ev.iter()
        .filter_map(|e| match e {
            ExerciseEvent::GatePassed { gate } => Some(*gate),
            _ => None,
        })
        .collect()
}

#[test]
fn a_reach_gate_is_passed_by_moving_out_between_its_poles_in_range_all_along() {
    let c = course();
    let (p0, g) = (&c.gates[0], &c.gates[1]);
    assert_eq!(g.kind, GateKind::ReachOut);
    let mut p = Progress::new(&c);
    let from = past_gate_0(&mut p, &c);
    // On along the arc to the gate's middle, then out through it.
    let mut ev = line(&mut p, &c, from, [g.angle, p0.radius, 1.0], 100);
    assert!(passed(&ev).is_empty(), "swinging on passes nothing");
    ev.extend(line(
        &mut p,
        &c,
        [g.angle, p0.radius, 1.0],
        [g.angle, g.radius + 0.3, 1.0],
        300,
    ));
    assert_eq!(passed(&ev), [1], "{ev:?}");
    assert!(ev.contains(&ExerciseEvent::ArcCompleted { arc: 0 }));
    assert_eq!(p.path_scores, [100.0, 100.0], "in range all along");
}

#[test]
fn the_ppo_goal_of_a_reach_gate_its_centre_is_met_by_a_straight_line_to_it() {
    // PPO's `gates` goal is the next gate's centre at mid height
    // (ppo::observe): a policy that drives straight at it passes the gate.
    let c = course();
    let g = &c.gates[1];
    let mut p = Progress::new(&c);
    let from = past_gate_0(&mut p, &c);
    let mid = (g.corridor_low + g.pole_height) / 2.0;
    // A few millimetres past the centre: a policy that stops on the circle
    // to the last ulp has not crossed it.
    let ev = line(&mut p, &c, from, [g.angle, g.radius + 0.005, mid], 400);
    assert_eq!(passed(&ev), [1], "{ev:?}");
}

#[test]
fn moving_in_across_a_reach_out_gate_or_swinging_across_it_passes_nothing() {
    let c = course();
    let (p0, g) = (&c.gates[0], &c.gates[1]);
    let mut p = Progress::new(&c);
    let from = past_gate_0(&mut p, &c);
    // Back along the arc (across gate 0's plane the wrong way), out far
    // beside the gate (unrelated motion), along the arc at its middle,
    // then in through it: the wrong way.
    let dir = c.arc_direction[g.arc];
    let far = g.angle - dir * (c.params.gap / 2.0 + NEAR_GATE + 0.5) / g.radius;
    let mut ev = line(&mut p, &c, from, [far, p0.radius, 1.0], 200);
    ev.extend(line(
        &mut p,
        &c,
        [far, p0.radius, 1.0],
        [far, g.radius + 0.5, 1.0],
        200,
    ));
    ev.extend(line(
        &mut p,
        &c,
        [far, g.radius + 0.5, 1.0],
        [g.angle, g.radius + 0.5, 1.0],
        200,
    ));
    ev.extend(line(
        &mut p,
        &c,
        [g.angle, g.radius + 0.5, 1.0],
        [g.angle, p0.radius, 1.0],
        200,
    ));
    assert!(passed(&ev).is_empty(), "{ev:?}");
    assert_eq!(p.restarts, 0, "{ev:?}");
}

#[test]
fn moving_out_beside_a_reach_gates_poles_restarts_the_arc_and_far_from_them_does_not() {
    let c = course();
    let (p0, g) = (&c.gates[0], &c.gates[1]);
    let dir = c.arc_direction[g.arc];
    let along = |m: f64| g.angle + dir * m / g.radius;
    // Just past the leading pole: a miss.
    let mut p = Progress::new(&c);
    past_gate_0(&mut p, &c);
    let off = along(c.params.gap / 2.0 + 0.5);
    let ev = line(
        &mut p,
        &c,
        [off, p0.radius, 1.0],
        [off, g.radius + 0.3, 1.0],
        300,
    );
    assert!(
        ev.contains(&ExerciseEvent::ArcRestarted {
            arc: 0,
            expected_gate: 1
        }),
        "{ev:?}"
    );
    assert_eq!(p.next_gate, 0);
    // Over the poles, through the window's line: a miss too.
    let mut p = Progress::new(&c);
    past_gate_0(&mut p, &c);
    let ev = line(
        &mut p,
        &c,
        [g.angle, p0.radius, 3.5],
        [g.angle, g.radius + 0.3, 3.5],
        300,
    );
    assert_eq!(p.restarts, 1, "{ev:?}");
    // Beyond NEAR_GATE of its poles: unrelated motion.
    let mut p = Progress::new(&c);
    past_gate_0(&mut p, &c);
    let far = along(c.params.gap / 2.0 + NEAR_GATE + 0.3);
    let ev = line(
        &mut p,
        &c,
        [far, p0.radius, 1.0],
        [far, g.radius + 0.3, 1.0],
        300,
    );
    assert!(ev.is_empty(), "{ev:?}");
}

#[test]
fn on_the_path_to_a_reach_gate_the_range_is_the_wedge_of_its_poles() {
    let c = course();
    let (p0, g) = (&c.gates[0], &c.gates[1]);
    let dir = c.arc_direction[g.arc];
    let mut p = Progress::new(&c);
    past_gate_0(&mut p, &c);
    // At any reach inside the wedge: in range.
    line(
        &mut p,
        &c,
        [g.angle, p0.radius, 1.0],
        [g.angle, p0.radius - 1.0, 1.0],
        100,
    );
    assert_eq!(p.path_out, 0.0);
    // Out of the wedge along the arc: out of range.
    let off = g.angle + dir * (c.params.gap / 2.0 + 0.3) / g.radius;
    line(
        &mut p,
        &c,
        [off, p0.radius, 1.0],
        [off, p0.radius - 1.0, 1.0],
        100,
    );
    assert!(p.path_out > 4.0, "{}", p.path_out);
}

#[test]
fn a_reach_in_gate_is_passed_moving_in_and_missed_beside_its_poles() {
    let c = course();
    let (prev, g) = (&c.gates[6], &c.gates[7]);
    assert_eq!(g.kind, GateKind::ReachIn);
    let dir = c.arc_direction[g.arc];
    // Arc 4 starts at gate 6: put the progress there.
    let mut p = Progress::new(&c);
    p.next_gate = 6;
    let start = [prev.angle - dir * 0.3, prev.radius, 1.0];
    let past = [prev.angle + dir * 0.02, prev.radius, 1.0];
    line(&mut p, &c, start, past, 200);
    assert_eq!(p.next_gate, 7);
    let mut beside = p.clone();
    // In through its middle: passed, in range all along.
    let mut ev = line(&mut p, &c, past, [g.angle, prev.radius, 1.0], 100);
    ev.extend(line(
        &mut p,
        &c,
        [g.angle, prev.radius, 1.0],
        [g.angle, g.radius - 0.3, 1.0],
        300,
    ));
    assert_eq!(passed(&ev), [7], "{ev:?}");
    assert_eq!(p.path_scores.last(), Some(&100.0));
    // In beside its leading pole: a miss restarts arc 4.
    let off = g.angle + dir * (c.params.gap / 2.0 + 0.5) / g.radius;
    let ev = line(
        &mut beside,
        &c,
        [off, prev.radius, 1.0],
        [off, g.radius - 0.3, 1.0],
        300,
    );
    assert!(
        ev.contains(&ExerciseEvent::ArcRestarted {
            arc: 4,
            expected_gate: 7
        }),
        "{ev:?}"
    );
}
