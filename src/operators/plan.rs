//! The path a scripted operator means to drive: for each arc, lift the
//! bucket over the poles to the arc's approach point, lower it into the
//! corridor, sweep through the gates along the arc (and out or in through
//! a reach gate at its end), and lift out after the last one — at the radius the operator judges each arc to lie at; on a
//! course with a finish, lift over the poles to it and set the bucket down.

use rand_chacha::ChaCha8Rng;

use crate::sim::course::Gate;
use crate::sim::Course;

/// A point on the plan in cylindrical coordinates about the swing axis:
/// polar angle (rad, world), radius (m), teeth height (m, world).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Waypoint {
    pub phi: f64,
    pub r: f64,
    pub z: f64,
}

/// Least height over every pole top for moving between arcs, m; the
/// profile's safety margin comes on top.
const MIN_CLEARANCE: f64 = 0.5;
/// Angle before the first and after the last gate of an arc, rad.
const LEAD_ANGLE: f64 = 0.18;
/// How far past a reach gate's circle the plan carries the bucket, m.
const REACH_LEAD: f64 = 0.6;

/// Teeth height for moving over the poles, m: the tallest pole top,
/// [`MIN_CLEARANCE`] and the operator's margin.
pub(super) fn safe_height(course: &Course, safety_margin: f64) -> f64 {
    course.tallest_pole() + MIN_CLEARANCE + safety_margin
}

/// Where a plan starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum PlanStart {
    /// The session's start: from where the bucket rests, low into the
    /// first arc's approach (as the real sessions' first path is).
    Session,
    /// An arc restart: lift over the poles into arc `.0`'s approach.
    Restart(usize),
}

/// How an operator judges each arc's radius: the error of each arc, m,
/// added to the radius of every waypoint of that arc (index = arc; a
/// missing entry is no error); at a reach gate it moves the waypoints along
/// the gate's circle instead (by error / radius in angle). One error per arc, not per waypoint, so the
/// sweep stays at one radius — the boom and stick work no harder — and the
/// swing carries the bucket into a pole or past the gate.
pub(super) type RadialErrors = Vec<f64>;

/// A fresh judgement of every arc's radius: one normal error per arc with a
/// standard deviation of `misjudgement` × the radius of the arc's first
/// gate. Drawn each time the operator plans (the start, every restart), from
/// the operator's own judgement stream; nothing is drawn when
/// `misjudgement` is 0.
pub(super) fn judge_radii(
    course: &Course,
    misjudgement: f64,
    rng: &mut ChaCha8Rng,
) -> RadialErrors {
    if misjudgement <= 0.0 {
        return Vec::new();
    }
    (0..course.arc_direction.len())
        .map(|arc| {
            let radius = course.gates[course.arc_gates(arc)]
                .first()
                .map_or(0.0, |g| g.radius);
            super::normal(rng) * misjudgement * radius
        })
        .collect()
}

/// The plan an operator of `profile` makes from `start`: it judges every
/// arc's radius afresh ([`judge_radii`], from its `judgement` stream) and
/// plans by that judgement — what it does at the start and at each restart.
pub(super) fn judged_plan(
    course: &Course,
    profile: &super::SkillProfile,
    start: PlanStart,
    judgement: &mut ChaCha8Rng,
) -> Vec<Waypoint> {
    let radial_errors = judge_radii(course, profile.misjudgement, judgement);
    plan(course, profile.safety_margin, start, &radial_errors)
}

/// The plan from `start` to the end of the course, for an operator keeping
/// `safety_margin` over the poles (m) and misjudging the arcs' radii by
/// `radial_errors`.
pub(super) fn plan(
    course: &Course,
    safety_margin: f64,
    start: PlanStart,
    radial_errors: &[f64],
) -> Vec<Waypoint> {
    let (from_arc, lift_in) = match start {
        PlanStart::Session => (0, false),
        PlanStart::Restart(arc) => (arc, true),
    };
    let z_safe = safe_height(course, safety_margin);
    let z_of = |g: &Gate| (g.corridor_low + g.pole_height) / 2.0 - 0.1;
    let mut out = Vec::new();
    for (arc, dir) in course.arc_direction.iter().enumerate().skip(from_arc) {
        let gates = &course.gates[course.arc_gates(arc)];
        let (Some(first), Some(last)) = (gates.first(), gates.last()) else {
            continue;
        };
        // The arc's judgement error moves every waypoint along the line of
        // the gate it leads through: a swing gate's radially, a reach
        // gate's along its circle.
        let error = radial_errors.get(arc).copied().unwrap_or(0.0);
        let swing_at = |phi: f64, r: f64, z: f64| Waypoint {
            phi,
            r: r + error,
            z,
        };
        let start = first.angle - dir * LEAD_ANGLE;
        if lift_in || arc > from_arc {
            out.push(swing_at(start, first.radius, z_safe));
        }
        out.push(swing_at(start, first.radius, z_of(first)));
        let mut r_before = first.radius;
        for g in gates {
            let sign = g.kind.radial_sign();
            if sign == 0.0 {
                out.push(swing_at(g.angle, g.radius, z_of(g)));
                r_before = g.radius;
            } else {
                // On along the arc to the reach gate's middle, then out
                // (or in) through it.
                let phi = g.angle + error / g.radius;
                out.push(Waypoint {
                    phi,
                    r: r_before + error,
                    z: z_of(g),
                });
                out.push(Waypoint {
                    phi,
                    r: g.radius + sign * REACH_LEAD,
                    z: z_of(g),
                });
            }
        }
        if last.kind.is_swing() {
            let end = swing_at(last.angle + dir * LEAD_ANGLE, last.radius, z_of(last));
            out.push(end);
            out.push(Waypoint { z: z_safe, ..end });
        } else if let Some(&through) = out.last() {
            // Lift while moving to the radius of where the course goes on
            // (the next arc's first gate, or the finish): far past a reach
            // gate the arm cannot lift the bucket over the poles, and the
            // next path's range is that radius's band.
            let next = course
                .gates
                .get(course.arc_gates(arc).end)
                .map(|g| g.radius);
            let r = next
                .or_else(|| course.finish().map(|f| f.radius))
                .unwrap_or(last.radius);
            // This arc's judgement still: the next arc's first waypoint,
            // at the same safe height, brings its own.
            out.push(Waypoint {
                r: r + error,
                z: z_safe,
                ..through
            });
        }
    }
    if let Some(finish) = course.finish() {
        // The final path: over the poles to the finish, then the bucket
        // down to the ground there (aimed under the set-down height, so
        // that the teeth reach it).
        out.push(Waypoint {
            phi: finish.angle,
            r: finish.radius,
            z: z_safe,
        });
        out.push(Waypoint {
            phi: finish.angle,
            r: finish.radius,
            z: crate::sim::course::SET_DOWN_AIM,
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;

    use super::*;
    use crate::sim::{Sim, SimConfig};

    /// The front sweep's course: its arcs alternate and it ends on its
    /// last gate, which the arc-by-arc walks below rely on.
    fn course() -> Course {
        let config = SimConfig {
            course: crate::sim::CourseParams::front_sweep(),
            ..SimConfig::default()
        };
        Sim::new(config, 7).expect("sim").course().clone()
    }

    #[test]
    fn no_misjudgement_draws_nothing_and_plans_the_gates_radii() {
        let course = course();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let untouched = rng.clone();
        let errors = judge_radii(&course, 0.0, &mut rng);
        assert!(errors.is_empty());
        assert_eq!(rng, untouched, "no draw from the judgement stream");
        let zero = vec![0.0; course.arc_direction.len()];
        let exact = plan(&course, 1.0, PlanStart::Session, &errors);
        assert_eq!(exact, plan(&course, 1.0, PlanStart::Session, &zero));
        // Every sweep waypoint sits on a gate's radius.
        for g in &course.gates {
            assert!(exact.iter().any(|w| w.phi == g.angle && w.r == g.radius));
        }
    }

    #[test]
    fn one_radial_error_per_arc_moves_every_waypoint_of_that_arc_alike() {
        let course = course();
        let arcs = course.arc_direction.len();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let errors = judge_radii(&course, 0.15, &mut rng);
        assert_eq!(errors.len(), arcs);
        assert!(errors.iter().all(|e| e.is_finite() && *e != 0.0));
        let exact = plan(&course, 1.0, PlanStart::Session, &[]);
        let judged = plan(&course, 1.0, PlanStart::Session, &errors);
        assert_eq!(exact.len(), judged.len());
        // Walk the plan arc by arc: each arc's waypoints begin at its
        // approach angle, before its first gate.
        let mut shifts: Vec<Vec<f64>> = vec![Vec::new(); arcs];
        let mut arc = 0;
        for (i, (a, b)) in exact.iter().zip(&judged).enumerate() {
            assert_eq!((a.phi, a.z), (b.phi, b.z), "only the radius moves");
            if i > 0 && arc + 1 < arcs {
                let next = &course.gates[course.arc_gates(arc + 1)];
                let lead = next[0].angle - course.arc_direction[arc + 1] * LEAD_ANGLE;
                if a.phi == lead && exact[i - 1].phi != lead {
                    arc += 1;
                }
            }
            shifts[arc].push(b.r - a.r);
        }
        for (arc, s) in shifts.iter().enumerate() {
            assert!(!s.is_empty(), "arc {arc} planned");
            for d in s {
                assert!(
                    (d - errors[arc]).abs() < 1e-12,
                    "arc {arc}: {d} vs {}",
                    errors[arc]
                );
            }
        }
        // A second judgement (a restart) is a fresh draw.
        let again = judge_radii(&course, 0.15, &mut rng);
        assert_ne!(errors, again);
    }

    /// Guards the judgement error at a reach gate: it moves the bucket
    /// along the gate's circle (the line its poles stand on), not across
    /// it, so a misjudging operator still reaches through and may touch a
    /// pole or miss the window, as at a swing gate.
    #[test]
    fn at_a_reach_gate_the_arcs_error_moves_the_waypoints_along_its_circle() {
        let config = SimConfig {
            course: crate::sim::CourseParams::round_with_reach_gates(),
            ..SimConfig::default()
        };
        let course = Sim::new(config, 7).expect("sim").course().clone();
        let g = &course.gates[1];
        let sign = g.kind.radial_sign();
        assert_eq!(sign, 1.0, "gate 1 reaches out");
        let through = |w: &Waypoint| (w.r - (g.radius + sign * REACH_LEAD)).abs() < 1e-9;
        let exact = plan(&course, 1.0, PlanStart::Session, &[]);
        let w = exact
            .iter()
            .find(|w| through(w))
            .expect("planned through gate 1");
        assert_eq!(w.phi, g.angle, "through its middle");
        let error = 0.4;
        let judged = plan(&course, 1.0, PlanStart::Session, &[error]);
        let v = judged
            .iter()
            .find(|w| through(w))
            .expect("still reaches through");
        assert!((v.phi - (g.angle + error / g.radius)).abs() < 1e-12);
        // The lift after it goes to the next arc's radius.
        let i = judged.iter().position(through).expect("through");
        let lift = judged[i + 1];
        assert_eq!(lift.phi, v.phi);
        assert!((lift.r - (course.gates[2].radius + error)).abs() < 1e-12);
    }
}
