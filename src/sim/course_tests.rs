//! Tests of the course layout and its parameters.

use super::*;

/// An edit of the defaults and the field its error must name.
type Case = (fn(&mut CourseParams), &'static str);

#[test]
fn the_front_sweep_has_the_real_exercises_eleven_goals_in_ten_paths() {
    let c = Course::generate(&CourseParams::front_sweep(), 1).expect("valid");
    assert_eq!(c.goal_count(), 11);
    assert_eq!(c.gates.len(), 10);
    let sizes: Vec<usize> = (0..6).map(|a| c.arc_gates(a).len()).collect();
    assert_eq!(sizes, DEFAULT_ARC_SIZES);
    // The first arc runs toward increasing angle, the second back, and
    // so on.
    assert_eq!(c.arc_direction, [1.0, -1.0, 1.0, -1.0, 1.0, -1.0]);
    assert!(c.gates[0].angle < c.gates[1].angle);
    assert!(c.gates[8].angle > c.gates[9].angle);
    // It starts just counter-clockwise of the front, where the bucket
    // rests at the default start.
    assert!(
        (0.0..0.5).contains(&c.gates[0].angle),
        "{}",
        c.gates[0].angle
    );
}

#[test]
fn arc_sizes_that_do_not_add_up_are_refused_and_empty_splits_evenly() {
    let mut p = CourseParams {
        gates: 12,
        ..CourseParams::front_sweep()
    };
    assert_eq!(field_of(&p), "course.arc_sizes");
    p.arc_sizes = vec![2, 1, 2, 1, 2, 0];
    p.gates = 8;
    assert_eq!(field_of(&p), "course.arc_sizes", "an empty arc");
    // Regression guard: counts that wrap around usize to `gates` (a
    // sum of 10 in a release build) are refused, not laid out.
    p.arcs = 2;
    p.gates = 10;
    p.arc_sizes = vec![usize::MAX, 11];
    assert_eq!(field_of(&p), "course.arc_sizes", "a wrapping sum");
    p.arc_sizes.clear();
    p.gates = 4;
    p.arcs = 2;
    assert_eq!(p.gates_per_arc(), vec![2, 2]);
    let c = Course::generate(&p, 1).expect("valid");
    assert_eq!((c.arc_gates(0), c.arc_gates(1)), (0..2, 2..4));
    p.gates = 5;
    p.arcs = 4;
    // 2 + 2 + 1 + 0: an even split that leaves an arc empty.
    assert_eq!(field_of(&p), "course.arcs");
}

#[test]
fn seeds_change_the_layout_and_repeat_exactly() {
    let p = CourseParams::front_sweep();
    let a = Course::generate(&p, 1).expect("valid");
    let b = Course::generate(&p, 1).expect("valid");
    let c = Course::generate(&p, 2).expect("valid");
    assert_eq!(a, b);
    assert_ne!(a.gates, c.gates);
}

fn field_of(p: &CourseParams) -> String {
    p.validate().expect_err("refused").field().to_string()
}

#[test]
fn negative_or_non_finite_jitter_is_refused() {
    for (i, v) in [
        (0, -0.05),
        (1, -0.2),
        (0, f64::NAN),
        (1, f64::INFINITY),
        (0, 1e300),
    ] {
        let mut p = CourseParams::front_sweep();
        p.jitter[i] = v;
        assert_eq!(field_of(&p), format!("course.jitter[{i}]"), "{v}");
        assert!(Course::generate(&p, 1).is_err());
    }
}

#[test]
fn negative_masses_and_radii_are_refused() {
    let d = CourseParams::front_sweep();
    let cases: [Case; 6] = [
        (|p| p.pole_mass = -4.0, "course.pole_mass"),
        (|p| p.ball_mass = -0.058, "course.ball_mass"),
        (|p| p.pole_radius = -0.025, "course.pole_radius"),
        (|p| p.ball_radius = -0.034, "course.ball_radius"),
        (|p| p.ball_radius = 1e-300, "course.ball_radius"),
        (|p| p.pole_mass = 0.0, "course.pole_mass"),
    ];
    for (edit, field) in cases {
        let mut p = d.clone();
        edit(&mut p);
        assert_eq!(field_of(&p), field);
    }
}

#[test]
fn layout_rules_name_their_field() {
    let d = CourseParams::front_sweep();
    let cases: [Case; 12] = [
        (|p| p.gates = 65, "course.gates"),
        (|p| p.arcs = 12, "course.arcs"),
        (|p| p.arc_sizes = vec![2, 2, 2, 2, 2, 2], "course.arc_sizes"),
        (|p| p.inner_radius = 3.0, "course.inner_radius"),
        (|p| p.arc_spacing = 3.0, "course.arc_spacing"),
        (|p| p.arc_spacing = -3.0, "course.arc_spacing"),
        (|p| p.sweep = -3.0, "course.sweep"),
        (|p| p.sector_gap = 0.5, "course.sweep"),
        (|p| p.sector_gap = -0.6, "course.sector_gap"),
        (|p| p.corridor_low = -1.0, "course.corridor_low"),
        (|p| p.pole_height = [2.2, 1.6], "course.pole_height[1]"),
        (|p| p.pole_height = [1.6, 50.0], "course.pole_height[1]"),
    ];
    for (edit, field) in cases {
        let mut p = d.clone();
        edit(&mut p);
        assert_eq!(field_of(&p), field);
    }
    let mut p = d.clone();
    p.corridor_low = 1.0;
    assert_eq!(field_of(&p), "course.pole_height[0]");
}

#[test]
fn a_partial_course_keeps_the_other_defaults_and_unknown_fields_are_refused() {
    let p: CourseParams = serde_json::from_str(r#"{"gates": 4}"#).expect("partial");
    assert_eq!(
        p,
        CourseParams {
            gates: 4,
            ..CourseParams::default()
        }
    );
    let e = serde_json::from_str::<CourseParams>(r#"{"poles": 4}"#).expect_err("refused");
    assert!(e.to_string().contains("unknown field `poles`"), "{e}");
}

#[test]
fn bad_parameters_are_rejected() {
    let p = CourseParams {
        gap: f64::NAN,
        ..CourseParams::front_sweep()
    };
    assert!(Course::generate(&p, 0).is_err());
    let p = CourseParams {
        gates: 0,
        ..CourseParams::front_sweep()
    };
    assert!(Course::generate(&p, 0).is_err());
}

#[test]
fn the_front_sweeps_final_path_is_off_unless_asked_and_left_out_of_its_json() {
    let c = Course::generate(&CourseParams::front_sweep(), 1).expect("valid");
    assert!(c.finish().is_none());
    let json = serde_json::to_string(&c).expect("json");
    assert!(!json.contains("return_to_start"), "{json}");
    assert!(!json.contains("finish"), "{json}");
    let on = CourseParams {
        return_to_start: true,
        ..CourseParams::front_sweep()
    };
    let c = Course::generate(&on, 1).expect("valid");
    let json = serde_json::to_string(&c).expect("json");
    assert!(json.contains("\"return_to_start\":true"), "{json}");
    // What a client draws: the zone itself, not a rule to recompute.
    assert!(json.contains("\"finish\":{\"angle\":"), "{json}");
    let back: Course = serde_json::from_str(&json).expect("parse");
    assert_eq!(back, c);
}

#[test]
fn a_finish_zone_holding_a_pole_is_refused_with_the_field_named() {
    // No gap between sectors and wide gates: the finish, half a sector
    // past the last arc's high end, holds that arc's first gate's pole.
    let params = CourseParams {
        return_to_start: true,
        sector_gap: 0.0,
        gap: 5.0,
        jitter: [0.0, 0.0],
        ..CourseParams::front_sweep()
    };
    // Refused by validation, before any seed is drawn.
    let err = params.validate().expect_err("a pole may stand in the zone");
    assert!(
        err.to_string().starts_with("course.return_to_start"),
        "{err}"
    );
    let err = Course::generate(&params, 1).expect_err("a pole in the zone");
    assert!(
        err.to_string().starts_with("course.return_to_start"),
        "{err}"
    );
    // The same layout without the final path is a valid course.
    let off = CourseParams {
        return_to_start: false,
        ..params
    };
    assert!(Course::generate(&off, 1).is_ok());
}

/// Guards the seed-free finish check: the default layout with the final
/// path validates, and then no seed puts a pole in the zone.
#[test]
fn with_the_final_path_every_seed_of_the_front_sweep_keeps_the_finish_clear() {
    let params = CourseParams {
        return_to_start: true,
        ..CourseParams::front_sweep()
    };
    params.validate().expect("valid");
    for seed in 0..200 {
        let c = Course::generate(&params, seed).expect("valid");
        let f = c.finish().expect("a finish");
        for i in 0..c.pole_count() {
            let ([x, y], _) = c.pole(i);
            // The post and every corner of its base plate.
            let w = POLE_BASE_HALF_WIDTH;
            for (dx, dy) in [(0.0, 0.0), (w, w), (w, -w), (-w, w), (-w, -w)] {
                let (px, py) = (x + dx, y + dy);
                assert!(
                    !f.set_down(py.atan2(px), px.hypot(py), 0.0),
                    "seed {seed}: pole {i} ({dx}, {dy})"
                );
            }
        }
    }
}

#[test]
fn a_finish_beyond_the_arcs_band_of_radii_is_refused() {
    // Six arcs from 7.5 m, 0.3 m apart: the last at 9.0 m, the finish at 9.3.
    let params = CourseParams {
        return_to_start: true,
        inner_radius: 7.5,
        ..CourseParams::front_sweep()
    };
    let err = params.validate().expect_err("the finish outside 4…9 m");
    assert!(
        err.to_string().starts_with("course.return_to_start"),
        "{err}"
    );
    assert!(err.to_string().contains("9.3"), "{err}");
    let off = CourseParams {
        return_to_start: false,
        ..params
    };
    off.validate()
        .expect("the same layout without the final path");
}

#[test]
fn a_clockwise_course_is_the_counter_clockwise_one_mirrored_about_its_heading() {
    let ccw = CourseParams::front_sweep();
    let cw = CourseParams {
        clockwise: true,
        ..ccw.clone()
    };
    let (a, b) = (
        Course::generate(&ccw, 3).expect("valid"),
        Course::generate(&cw, 3).expect("valid"),
    );
    let dirs: Vec<f64> = a.arc_direction.iter().map(|d| -d).collect();
    assert_eq!(b.arc_direction, dirs);
    for (g, h) in a.gates.iter().zip(&b.gates) {
        let mirrored = 2.0 * ccw.heading - g.angle;
        assert!(
            wrap_angle(h.angle - mirrored).abs() < 1e-12,
            "{} ≠ {mirrored}",
            h.angle
        );
        assert_eq!((h.radius, h.pole_height), (g.radius, g.pole_height));
        // The poles stand at the gate's angle and radii.
        let (s, c) = h.angle.sin_cos();
        assert!((h.poles[0][0] - (h.radius - ccw.gap / 2.0) * c).abs() < 1e-12);
        assert!((h.poles[1][1] - (h.radius + ccw.gap / 2.0) * s).abs() < 1e-12);
    }
    // Off by default, and left out of the course JSON when off.
    let json = serde_json::to_string(&ccw).expect("json");
    assert!(
        !json.contains("clockwise") && !json.contains("one_way"),
        "{json}"
    );
}

#[test]
fn a_one_way_course_runs_every_arc_its_way_and_its_gates_follow_in_order() {
    let p = CourseParams {
        one_way: true,
        ..CourseParams::front_sweep()
    };
    let c = Course::generate(&p, 2).expect("valid");
    assert_eq!(c.arc_direction, vec![1.0; 6]);
    for w in c.gates.windows(2) {
        assert!(
            w[1].angle > w[0].angle,
            "{} then {}",
            w[0].angle,
            w[1].angle
        );
    }
}

#[test]
fn the_course_round_the_machine_counts_its_angles_on_round_to_a_finish_at_its_start() {
    let p = CourseParams::round_the_machine();
    for seed in 0..50 {
        let c = Course::generate(&p, seed).expect("valid");
        assert_eq!(c.goal_count(), 11);
        assert_eq!(c.arc_direction, vec![-1.0; 6]);
        let first = c.gates[0].angle;
        assert!(
            (-0.6..-0.4).contains(&first),
            "seed {seed}: first gate at {first}"
        );
        for w in c.gates.windows(2) {
            assert!(w[1].angle < w[0].angle, "seed {seed}: clockwise, unwrapped");
        }
        let f = c.finish().expect("the final path is on");
        // A whole turn: straight ahead, counted on round from the last gate.
        let tau = std::f64::consts::TAU;
        assert!(
            (f.angle + tau).abs() < 1e-9,
            "seed {seed}: finish at {}",
            f.angle
        );
        let last = c.gates[9].angle;
        assert!((0.0..std::f64::consts::PI).contains(&(last - f.angle)));
    }
}

#[test]
fn a_sweep_that_overlaps_itself_round_the_machine_is_refused() {
    let round = CourseParams::round_the_machine();
    let mut p = CourseParams {
        sweep: std::f64::consts::TAU - round.sector_gap + 0.01,
        return_to_start: false,
        ..round.clone()
    };
    assert_eq!(field_of(&p), "course.sweep", "the last arc on the first");
    p.sweep -= 0.02;
    assert!(
        p.validate().is_ok(),
        "a gap between the last arc and the first"
    );
    // With the final path the finish would lie on the first arc's poles.
    p.return_to_start = true;
    assert_eq!(field_of(&p), "course.return_to_start");
}

/// Regression guard: gates more than half a turn apart keep their order
/// (an unwrapping gate by gate once turned the second one back, and the
/// operator could never pass it).
#[test]
fn gates_more_than_half_a_turn_apart_keep_the_way_they_were_laid() {
    for clockwise in [false, true] {
        let p = CourseParams {
            gates: 2,
            arcs: 1,
            arc_sizes: Vec::new(),
            sweep: 3.3,
            heading: 0.25 + 3.3 / 2.0,
            jitter: [0.0, 0.0],
            clockwise,
            ..CourseParams::front_sweep()
        };
        let c = Course::generate(&p, 1).expect("valid");
        let step = c.gates[1].angle - c.gates[0].angle;
        let want = if clockwise { -3.3 } else { 3.3 };
        assert!((step - want).abs() < 1e-9, "clockwise {clockwise}: {step}");
    }
}

#[test]
fn arc_radii_lay_each_arc_and_the_finish_where_they_say() {
    let p = CourseParams {
        arc_radii: vec![6.3, 5.8, 7.6, 7.4, 8.2, 4.8, 8.0],
        jitter: [0.0, 0.0],
        ..CourseParams::round_the_machine()
    };
    let c = Course::generate(&p, 1).expect("valid");
    for g in &c.gates {
        assert_eq!(g.radius, p.arc_radii[g.arc], "gate {}", g.index);
    }
    assert_eq!(c.finish().map(|f| f.radius), Some(8.0));
    // Without the finish's entry it lies one spacing past the last arc.
    let q = CourseParams {
        arc_radii: p.arc_radii[..6].to_vec(),
        ..p.clone()
    };
    let f = Course::generate(&q, 1)
        .expect("valid")
        .finish()
        .expect("finish");
    assert!((f.radius - (4.8 + q.arc_spacing)).abs() < 1e-12);
    // Empty (the default) spaces them as before, and the JSON says nothing.
    assert_eq!(CourseParams::front_sweep().arc_radius(5), 6.5 + 5.0 * 0.3);
    let json = serde_json::to_string(&CourseParams::front_sweep()).expect("json");
    assert!(!json.contains("arc_radii"), "{json}");
}

#[test]
fn arc_radii_of_the_wrong_count_or_out_of_reach_are_refused() {
    let mut p = CourseParams {
        arc_radii: vec![6.5; 5],
        ..CourseParams::front_sweep()
    };
    assert_eq!(field_of(&p), "course.arc_radii", "five radii for six arcs");
    p.arc_radii = vec![6.5; 8];
    assert_eq!(field_of(&p), "course.arc_radii", "eight");
    p.arc_radii = vec![6.5, 6.8, 7.1, 9.5, 7.7, 8.0];
    assert_eq!(field_of(&p), "course.arc_radii[3]");
    p.arc_radii = vec![6.5, 6.8, 7.1, f64::NAN, 7.7, 8.0];
    assert_eq!(field_of(&p), "course.arc_radii[3]");
    p.arc_radii = vec![6.5, 6.8, 7.1, 7.4, 7.7, 8.0];
    assert!(p.validate().is_ok());
}
