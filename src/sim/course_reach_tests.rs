//! Tests of reach gates' layout and validation.

use super::*;
use crate::sim::course::{wrap_angle, Course, MAX_GATES};

/// The course round the machine with reach gates (1 out, 7 and 9 in).
fn reach_params() -> CourseParams {
    CourseParams::round_with_reach_gates()
}

/// An edit of the reach preset and the field its error must name.
type Case = (fn(&mut CourseParams), &'static str);

fn field_of(p: &CourseParams) -> String {
    p.validate().expect_err("refused").field().to_string()
}

#[test]
fn a_reach_gate_stands_across_the_arc_with_its_trailing_pole_on_the_radial_line_of_the_gate_before_it(
) {
    let p = reach_params();
    for seed in 0..30 {
        let c = Course::generate(&p, seed).expect("valid");
        for (index, kind) in [
            (1, GateKind::ReachOut),
            (7, GateKind::ReachIn),
            (9, GateKind::ReachIn),
        ] {
            let (prev, g) = (&c.gates[index - 1], &c.gates[index]);
            assert_eq!((g.kind, prev.kind), (kind, GateKind::Swing), "seed {seed}");
            assert_eq!(g.arc, prev.arc);
            let expected = prev.radius + kind.radial_sign() * p.reach_distance;
            assert!(
                (g.radius - expected).abs() < 1e-12,
                "seed {seed} gate {index}"
            );
            let dir = c.arc_direction[g.arc];
            for (i, pole) in g.poles.iter().enumerate() {
                let (r, phi) = (pole[0].hypot(pole[1]), pole[1].atan2(pole[0]));
                assert!((r - g.radius).abs() < 1e-9, "on the gate's circle");
                // gap/2 of arc either side of its middle, trailing first.
                let along = wrap_angle(phi - g.angle) * g.radius * dir;
                let want = if i == 0 { -p.gap / 2.0 } else { p.gap / 2.0 };
                assert!(
                    (along - want).abs() < 1e-9,
                    "seed {seed} gate {index} pole {i}: {along}"
                );
            }
            let trailing = g.poles[0][1].atan2(g.poles[0][0]);
            assert!(wrap_angle(trailing - prev.angle).abs() < 1e-12);
        }
    }
}

#[test]
fn the_gates_after_a_reach_gate_are_drawn_as_without_it() {
    let with = reach_params();
    let without = CourseParams {
        reach_out: Vec::new(),
        reach_in: Vec::new(),
        ..with.clone()
    };
    for seed in [1, 2, 3] {
        let (a, b) = (
            Course::generate(&with, seed).expect("valid"),
            Course::generate(&without, seed).expect("valid"),
        );
        for (x, y) in a.gates.iter().zip(&b.gates) {
            assert_eq!(
                x.pole_height, y.pole_height,
                "seed {seed}: every gate draws its numbers"
            );
        }
        // Arcs 1, 2 and 3 have no reach gate: laid exactly alike.
        for g in 2..6 {
            assert_eq!(a.gates[g], b.gates[g], "seed {seed} gate {g}");
        }
        assert_eq!(a.finish, b.finish);
    }
}

#[test]
fn a_reach_gate_must_be_the_last_of_an_arc_of_two_or_more() {
    let cases: [Case; 6] = [
        (|p| p.reach_out = vec![0], "course.reach_out"),
        (|p| p.reach_out = vec![2], "course.reach_out"),
        (|p| p.reach_in = vec![10], "course.reach_in"),
        (|p| p.reach_in = vec![MAX_GATES * 4], "course.reach_in"),
        (|p| p.reach_in = vec![1, 7], "course.reach_in"),
        (|p| p.reach_out = vec![1, 1], "course.reach_out"),
    ];
    for (i, (edit, field)) in cases.iter().enumerate() {
        let mut p = reach_params();
        p.reach_in.clear();
        edit(&mut p);
        if i == 4 {
            p.reach_out = vec![1];
        }
        assert_eq!(field_of(&p), *field, "case {i}: {p:?}");
    }
    assert!(reach_params().validate().is_ok());
}

#[test]
fn a_reach_distance_whose_plates_could_touch_or_whose_circle_leaves_the_band_is_refused() {
    let mut p = reach_params();
    p.reach_distance = min_distance(p.gap) - 0.01;
    assert_eq!(field_of(&p), "course.reach_distance");
    p.reach_distance = f64::NAN;
    assert_eq!(field_of(&p), "course.reach_distance");
    // Out from the outermost arc (7.7 m) leaves the 9 m band.
    let mut p = reach_params();
    p.reach_in = vec![7];
    p.reach_out = vec![1, 9];
    let err = p.validate().expect_err("refused");
    assert_eq!(err.field(), "course.reach_distance");
    assert!(err.to_string().contains("reach gate 9's circle"), "{err}");
}

#[test]
fn a_reach_gate_whose_poles_could_stand_on_another_gates_is_refused() {
    // Without gaps between the sectors, the inward reach gate of arc 4
    // (its gap of arc 0.59 rad at 5.1 m) runs into arc 5's first gate.
    let p = CourseParams {
        sector_gap: 0.0,
        ..reach_params()
    };
    let err = p.validate().expect_err("refused");
    assert_eq!(err.field(), "course.reach_distance");
    assert!(err.to_string().contains("stand on gate 8"), "{err}");
}

/// Guards the swing gates' room beside a reach gate: without it they were
/// laid backwards or outside the sector, where the finish check does not
/// look (found in review).
#[test]
fn a_reach_gate_that_leaves_its_swing_gates_no_room_is_refused() {
    // The default's sectors are 0.31 rad; an inward reach gate at 5.3 m
    // takes 0.57 of it.
    let p = CourseParams {
        reach_in: vec![7],
        ..CourseParams::front_sweep()
    };
    let err = p.validate().expect_err("refused");
    assert!(
        err.to_string().contains("leaves arc 4's swing gates"),
        "{err}"
    );
    // One arc of three, its reach gate's 0.75 rad in a 0.2 rad sweep.
    let p = CourseParams {
        gates: 3,
        arcs: 1,
        arc_sizes: vec![3],
        inner_radius: 9.0,
        sweep: 0.2,
        jitter: [0.0, 0.0],
        reach_in: vec![2],
        reach_distance: 5.0,
        ..CourseParams::front_sweep()
    };
    assert_eq!(field_of(&p), "course.reach_distance");
}

/// An alternating course's odd arcs run back: a reach gate there is laid
/// from its swing gate the other way, and still stands clear.
#[test]
fn on_an_arc_that_runs_back_a_reach_gate_is_laid_the_other_way() {
    let p = CourseParams {
        one_way: false,
        reach_in: vec![9],
        sector_gap: 0.3,
        ..reach_params()
    };
    for seed in 0..20 {
        let c = Course::generate(&p, seed).expect("valid");
        let (prev, g) = (&c.gates[8], &c.gates[9]);
        let dir = c.arc_direction[5];
        assert_eq!(dir, 1.0, "clockwise, arc 5 runs back: counter-clockwise");
        let ahead = wrap_angle(g.angle - prev.angle) * dir;
        assert!(
            ahead > 0.0,
            "seed {seed}: laid {ahead} rad on from its swing gate"
        );
    }
    no_plates_touch(&p, 20);
}
/// No two gates' plates within two half-diagonals on seeds `0..seeds`.
fn no_plates_touch(p: &CourseParams, seeds: u64) {
    let clearance = 2.0 * POLE_BASE_HALF_WIDTH * std::f64::consts::SQRT_2;
    for seed in 0..seeds {
        let c = Course::generate(p, seed).expect("valid");
        let poles: Vec<(usize, [f64; 2])> = c
            .gates
            .iter()
            .flat_map(|g| g.poles.iter().map(move |q| (g.index, *q)))
            .collect();
        for (i, (ga, a)) in poles.iter().enumerate() {
            for (gb, b) in &poles[i + 1..] {
                if ga != gb {
                    let d = (a[0] - b[0]).hypot(a[1] - b[1]);
                    assert!(
                        d >= clearance,
                        "seed {seed}: gates {ga} and {gb} poles {d} m apart"
                    );
                }
            }
        }
    }
}

#[test]
fn no_two_gates_plates_touch_on_any_seed_of_a_course_that_validates() {
    no_plates_touch(&reach_params(), 50);
}

#[test]
fn a_course_without_reach_gates_says_nothing_of_them_in_its_json() {
    let json = serde_json::to_string(&CourseParams::default()).expect("json");
    assert!(!json.contains("reach"), "{json}");
    let json = serde_json::to_string(&reach_params()).expect("json");
    assert!(json.contains(r#""reach_in":[7,9]"#), "{json}");
}
