//! The final path of a course with `return_to_start` (docs/SIMULATOR.md,
//! "The final path"): the last gate does not end the exercise, the set-down
//! at the finish does.

use super::*;
use crate::sim::course::{CourseParams, SET_DOWN_HEIGHT};

fn course(return_to_start: bool) -> Course {
    let params = CourseParams {
        return_to_start,
        ..CourseParams::front_sweep()
    };
    Course::generate(&params, 3).expect("valid")
}

/// One update with the teeth at polar angle `phi` (rad), radius `r` and
/// height `z` (m), `dt` s after the last.
fn at(p: &mut Progress, c: &Course, phi: f64, r: f64, z: f64, dt: f64) -> Vec<ExerciseEvent> {
    let mut ev = Vec::new();
    p.update(c, &[r * phi.cos(), r * phi.sin(), z], dt, &mut ev);
    ev
}

/// Through every gate in order, 1 m up, each crossed by a small step in
/// its arc's direction (the jumps between gates cross no plane they could
/// pass or miss: they end before the next gate's plane).
fn pass_every_gate(p: &mut Progress, c: &Course) -> Vec<ExerciseEvent> {
    let mut ev = Vec::new();
    for g in &c.gates {
        let dir = c.arc_direction[g.arc];
        ev.extend(at(p, c, g.angle - dir * 0.01, g.radius, 1.0, 1.0));
        ev.extend(at(p, c, g.angle + dir * 0.01, g.radius, 1.0, 1.0));
    }
    ev
}

#[test]
fn without_return_to_start_the_last_gate_completes_the_exercise() {
    let c = course(false);
    assert!(c.finish().is_none());
    let mut p = Progress::new(&c);
    let ev = pass_every_gate(&mut p, &c);
    assert!(p.complete(&c));
    assert_eq!(p.goals_met(), c.goal_count());
    assert!(ev.contains(&ExerciseEvent::ExerciseCompleted));
}

#[test]
fn with_a_finish_the_last_gate_leaves_a_final_path_that_the_set_down_ends() {
    let c = course(true);
    let f = c.finish().expect("a finish");
    let mut p = Progress::new(&c);
    let ev = pass_every_gate(&mut p, &c);
    assert!(p.gates_passed(&c) && !p.complete(&c));
    assert!(!ev.contains(&ExerciseEvent::ExerciseCompleted), "{ev:?}");
    assert_eq!(p.goals_met(), c.goal_count());
    let (scores, total_out, path_time) =
        (p.path_scores.clone(), p.total_out, p.completed_path_time);
    // Over the poles to the finish: the final path's time runs, in range.
    let top = c.tallest_pole() + 1.0;
    for _ in 0..10 {
        assert!(at(&mut p, &c, f.angle, f.radius, top, 1.0).is_empty());
    }
    assert!(!p.complete(&c));
    assert_eq!((p.path_time, p.path_out), (10.0, 0.0));
    // Beside the finish's band it is out of range, and no set-down.
    at(&mut p, &c, f.angle, f.radius + f.half_size + 0.5, 0.1, 2.0);
    assert_eq!(p.path_out, 2.0);
    assert!(!p.complete(&c));
    // Above the set-down height in the zone: not yet.
    at(&mut p, &c, f.angle, f.radius, SET_DOWN_HEIGHT + 0.05, 1.0);
    assert!(!p.complete(&c));
    let ev = at(&mut p, &c, f.angle, f.radius, SET_DOWN_HEIGHT - 0.05, 1.0);
    assert_eq!(ev, vec![ExerciseEvent::ExerciseCompleted]);
    assert!(p.complete(&c));
    // The final path meets no goal: no path score, total or average moves.
    assert_eq!(p.path_scores, scores);
    assert_eq!((p.total_out, p.completed_path_time), (total_out, path_time));
    assert_eq!(p.goals_met(), c.goal_count());
    // Complete, nothing more happens.
    assert!(at(&mut p, &c, f.angle, f.radius, 0.0, 1.0).is_empty());
}

#[test]
fn a_set_down_away_from_the_finish_or_before_the_last_gate_ends_nothing() {
    let c = course(true);
    let f = c.finish().expect("a finish");
    let mut p = Progress::new(&c);
    // At the finish before any gate: the exercise goes on.
    at(&mut p, &c, f.angle, f.radius, 0.0, 1.0);
    at(&mut p, &c, f.angle, f.radius, 0.0, 1.0);
    assert!(!p.set_down && !p.complete(&c));
    pass_every_gate(&mut p, &c);
    // Along the arc beyond the zone's half size, on the ground: no.
    let off = (f.half_size + 0.3) / f.radius;
    at(&mut p, &c, f.angle + off, f.radius, 0.0, 1.0);
    at(&mut p, &c, f.angle - off, f.radius, 0.0, 1.0);
    assert!(!p.complete(&c));
    assert!(f.set_down(f.angle + 0.5 * off, f.radius - 0.5 * f.half_size, 0.0));
}

#[test]
fn the_finish_is_where_one_more_arc_would_begin_clear_of_every_pole() {
    let c = course(true);
    let f = c.finish().expect("a finish");
    let p = &c.params;
    assert_eq!(f.radius, p.inner_radius + p.arcs as f64 * p.arc_spacing);
    assert_eq!(f.half_size, p.gap / 2.0);
    // Beyond the last arc's sector, in the direction the arcs are laid.
    let last = c.gates.last().expect("gates");
    assert!(
        f.angle > last.angle + p.sector_gap,
        "{} vs {}",
        f.angle,
        last.angle
    );
    // No pole stands in the zone: a set-down there touches none.
    for i in 0..c.pole_count() {
        let ([x, y], _) = c.pole(i);
        assert!(
            !f.set_down(y.atan2(x), x.hypot(y), 0.0),
            "pole {i} in the finish zone"
        );
    }
}
