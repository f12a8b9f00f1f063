//! Arc Swipe progress: which gate is next, gate passes and misses, arc
//! restarts and the path-range timers. Pure: it reads the bucket teeth
//! position each step and nothing else.
//!
//! Rules:
//! - gates are taken in order; the teeth pass gate `g` when they cross its
//!   line in its direction of passing ([`Gate::side`]: a swing gate's
//!   radial plane in the arc's direction, a reach gate's circle outward or
//!   inward, `sim::gate`) between the poles (less than `gap/2` minus the
//!   pole radius from its centre along the line, [`Gate::off_centre`]) and
//!   no higher than the pole top (no floor above the ground: real goals
//!   are met with the teeth on it);
//! - crossing the expected gate's line outside that window but within
//!   [`NEAR_GATE`] of the poles is a miss, and passing a later gate of the
//!   same arc first is a skip: either restarts the arc (the next gate is the
//!   arc's first again);
//! - `Exercise Number of goals met` counts the start (goal 1 from t = 0, as
//!   Vortex counts it) and the distinct gates passed;
//! - a path runs from one goal to the next: the first from the start, each
//!   next one from the gate just passed (Vortex's `Current path time`
//!   restarts at every goal). An arc restart does not end the path: its
//!   time runs on until a gate is passed, but the time out of range it
//!   had gathered is discarded (Vortex: `Current path time out of range`
//!   falls to 0 at every real restart). Time with the teeth outside the
//!   path's range is time out of range: the band through the next gate's
//!   poles (off its centre by at most `gap/2`: for a swing gate the
//!   annulus around its radius, for a reach gate the wedge of its poles'
//!   angles, which the gate before it borders) and, in height, anything up to a ceiling
//!   (no floor: a low bucket is in range), where the ceiling is the
//!   gate's pole top for a path along its arc and [`LIFT_HEADROOM`] over
//!   the course's tallest pole for a path that changes arc (it has to lift
//!   over the poles; the first path, from the start at the first arc's
//!   approach, is a low one). Passing a gate met before (after an arc
//!   restart) is no new goal: the path runs on. A completed path scores
//!   `100 · (1 − out / path time)` and adds its time out of range to the
//!   total (`Total time out of path` moves only at goals, as Vortex's);
//!   `Average score per path` is the mean over completed paths, 0 while
//!   none is complete.
//! - with the course's `return_to_start` (off by default) the last gate
//!   does not end the exercise: a final path follows, from the last gate
//!   to the finish ([`Course::finish`]), a path that changes arc (its
//!   ceiling [`LIFT_HEADROOM`] over the tallest pole, its radial band
//!   the finish's), and the exercise is complete when the teeth are set
//!   down in the finish zone. The final path meets no goal: its time runs
//!   in `Current path time` and its time out of range in `Current path
//!   time out of range`, but it adds to no average and to `Total time out
//!   of path` nothing (the real sessions' averages and totals do not move
//!   after the last goal). It has no gates, so no restarts.

use serde::{Deserialize, Serialize};

use crate::sim::course::{Course, Gate};

/// Distance of the teeth at `tip` from gate `g`'s centre along its line, m
/// ([`Gate::off_centre`]).
fn off_centre(course: &Course, g: usize, tip: &[f64; 3]) -> f64 {
    course.gates[g].off_centre(tip[1].atan2(tip[0]), tip[0].hypot(tip[1]))
}

/// Radial distance outside the poles within which crossing a gate plane is
/// a miss rather than unrelated motion, m.
pub const NEAR_GATE: f64 = 1.5;

/// Height over the course's tallest pole that a path changing arc may lift
/// to and stay in range, m (the real sessions' lifts reach 2.5–4 m over
/// poles about 2 m tall).
pub const LIFT_HEADROOM: f64 = 2.0;

/// What happened to the exercise in one step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ExerciseEvent {
    /// A gate was passed in order.
    GatePassed {
        /// Gate index.
        gate: usize,
    },
    /// The expected gate was missed or skipped; the arc restarts.
    ArcRestarted {
        /// Arc index.
        arc: usize,
        /// The gate that was expected.
        expected_gate: usize,
    },
    /// A path ended: the gate it led to was passed.
    PathCompleted {
        /// The gate the path led to.
        gate: usize,
        /// Its path score, 0…100.
        path_score: f64,
    },
    /// The last gate of an arc was passed.
    ArcCompleted {
        /// Arc index.
        arc: usize,
    },
    /// The exercise is complete: every arc, and on a course with a finish
    /// the set-down there.
    ExerciseCompleted,
}

/// Exercise progress state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Progress {
    /// Index of the next gate to pass (== gate count when complete).
    pub next_gate: usize,
    /// Whether each gate has been passed at least once.
    pub met: Vec<bool>,
    /// Arc restarts so far.
    pub restarts: u32,
    /// Time since the current path started, s.
    pub path_time: f64,
    /// Time out of range in the current path, s.
    pub path_out: f64,
    /// Time out of range over the completed paths, s (a path adds its own
    /// when its goal is met; a restart's discarded time never counts).
    pub total_out: f64,
    /// Scores of completed paths.
    pub path_scores: Vec<f64>,
    /// Summed durations of completed paths, s.
    pub completed_path_time: f64,
    /// Whether the bucket has been set down at the finish (a course with
    /// `return_to_start` only).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub set_down: bool,
    prev_tip: Option<[f64; 3]>,
}

impl Progress {
    /// Fresh progress for `course`.
    pub fn new(course: &Course) -> Self {
        Self {
            next_gate: 0,
            met: vec![false; course.gates.len()],
            restarts: 0,
            path_time: 0.0,
            path_out: 0.0,
            total_out: 0.0,
            path_scores: Vec::new(),
            completed_path_time: 0.0,
            set_down: false,
            prev_tip: None,
        }
    }

    /// Whether every gate has been passed in order.
    pub fn gates_passed(&self, course: &Course) -> bool {
        self.next_gate >= course.gates.len()
    }

    /// Whether the exercise is complete: every gate passed and, on a
    /// course with a finish, the bucket set down there.
    pub fn complete(&self, course: &Course) -> bool {
        self.gates_passed(course) && (self.set_down || course.finish().is_none())
    }

    /// Goals met as Vortex counts them: the start and the distinct gates
    /// passed.
    pub fn goals_met(&self) -> usize {
        crate::sim::course::START_GOALS + self.met.iter().filter(|m| **m).count()
    }

    /// Mean score of completed paths (0 while none).
    pub fn average_path_score(&self) -> f64 {
        if self.path_scores.is_empty() {
            0.0
        } else {
            self.path_scores.iter().sum::<f64>() / self.path_scores.len() as f64
        }
    }

    /// Score of the current path so far.
    pub fn current_path_score(&self) -> f64 {
        if self.path_time > 0.0 {
            100.0 * (1.0 - self.path_out / self.path_time)
        } else {
            100.0
        }
    }

    /// Highest teeth height in range on the path to gate `g`, m: its pole
    /// top along its arc and on the first path (the start lies at the first
    /// arc's approach: a low path, as the real sessions' first one),
    /// [`LIFT_HEADROOM`] over the tallest pole when the path comes from
    /// another arc.
    fn ceiling(&self, course: &Course, g: usize) -> f64 {
        let gate = &course.gates[g];
        let low_path = g == 0 || g > course.arc_gates(gate.arc).start;
        if low_path {
            gate.pole_height
        } else {
            Self::lift_ceiling(course)
        }
    }

    /// Highest teeth height in range on a path that changes arc (the final
    /// path included), m: [`LIFT_HEADROOM`] over the tallest pole.
    fn lift_ceiling(course: &Course) -> f64 {
        course.tallest_pole() + LIFT_HEADROOM
    }

    /// Where the teeth are across gate `g`'s line in its direction of
    /// passing ([`crate::sim::gate::Gate::side`]).
    fn side(course: &Course, g: usize, tip: &[f64; 3]) -> f64 {
        let gate = &course.gates[g];
        gate.side(
            tip[1].atan2(tip[0]),
            tip[0].hypot(tip[1]),
            course.arc_direction[gate.arc],
        )
    }

    /// Whether the teeth at `tip` are between gate `g`'s poles (pole
    /// radius included) and no higher than its top.
    fn in_window(course: &Course, g: usize, tip: &[f64; 3]) -> bool {
        let gate = &course.gates[g];
        let half = course.params.gap / 2.0 - course.params.pole_radius;
        off_centre(course, g, tip) < half && tip[2] <= gate.pole_height
    }

    /// Advance by `dt` with the teeth at world position `tip` (m).
    pub fn update(
        &mut self,
        course: &Course,
        tip: &[f64; 3],
        dt: f64,
        events: &mut Vec<ExerciseEvent>,
    ) {
        if self.complete(course) {
            return;
        }
        let r = tip[0].hypot(tip[1]);
        let z = tip[2];
        self.path_time += dt;
        if let (true, Some(finish)) = (self.gates_passed(course), course.finish()) {
            // The final path: lift over the poles, set down at the finish.
            let in_range = (r - finish.radius).abs() <= course.params.gap / 2.0
                && z <= Self::lift_ceiling(course);
            if !in_range {
                self.path_out += dt;
            }
            self.prev_tip = Some(*tip);
            if finish.set_down(tip[1].atan2(tip[0]), r, z) {
                self.set_down = true;
                events.push(ExerciseEvent::ExerciseCompleted);
            }
            return;
        }
        let in_range = off_centre(course, self.next_gate, tip) <= course.params.gap / 2.0
            && z <= self.ceiling(course, self.next_gate);
        if !in_range {
            self.path_out += dt;
        }

        let Some(prev) = self.prev_tip.replace(*tip) else {
            return;
        };
        let crossed =
            |g: usize| Gate::crossed(Self::side(course, g, &prev), Self::side(course, g, tip));
        let g = self.next_gate;
        let arc = course.gates[g].arc;
        if crossed(g) {
            if Self::in_window(course, g, tip) {
                self.pass(course, g, events);
            } else if off_centre(course, g, tip) < course.params.gap / 2.0 + NEAR_GATE {
                self.restart(course, arc, g, events);
            }
            return;
        }
        let skipped = (g + 1..course.arc_gates(arc).end)
            .any(|later| crossed(later) && Self::in_window(course, later, tip));
        if skipped {
            self.restart(course, arc, g, events);
        }
    }

    fn pass(&mut self, course: &Course, g: usize, events: &mut Vec<ExerciseEvent>) {
        // After an arc restart the next gate may be one already met: passing
        // it again is no new goal, so the path runs on to the next one
        // (Vortex: `Average time per path` = total path time / (goals − 1)).
        let new_goal = !self.met[g];
        self.met[g] = true;
        events.push(ExerciseEvent::GatePassed { gate: g });
        if new_goal {
            let path_score = self.current_path_score();
            self.path_scores.push(path_score);
            self.completed_path_time += self.path_time;
            self.total_out += self.path_out;
            events.push(ExerciseEvent::PathCompleted {
                gate: g,
                path_score,
            });
            self.path_time = 0.0;
            self.path_out = 0.0;
        }
        let arc = course.gates[g].arc;
        self.next_gate = g + 1;
        if self.next_gate == course.arc_gates(arc).end {
            events.push(ExerciseEvent::ArcCompleted { arc });
        }
        if self.complete(course) {
            events.push(ExerciseEvent::ExerciseCompleted);
        }
    }

    fn restart(
        &mut self,
        course: &Course,
        arc: usize,
        expected_gate: usize,
        events: &mut Vec<ExerciseEvent>,
    ) {
        self.restarts += 1;
        self.path_out = 0.0;
        self.next_gate = course.arc_gates(arc).start;
        events.push(ExerciseEvent::ArcRestarted { arc, expected_gate });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::course::CourseParams;

    fn sweep(
        p: &mut Progress,
        c: &Course,
        r: f64,
        z: f64,
        from: f64,
        to: f64,
    ) -> Vec<ExerciseEvent> {
        let mut ev = Vec::new();
        let n = 2000;
        for k in 0..=n {
            let a = from + (to - from) * k as f64 / n as f64;
            p.update(c, &[r * a.cos(), r * a.sin(), z], 0.01, &mut ev);
        }
        ev
    }

    #[test]
    fn clean_arc_passes_every_gate_in_order() {
        let c = Course::generate(&CourseParams::front_sweep(), 3).expect("valid");
        let mut p = Progress::new(&c);
        let r = c.gates[0].radius;
        let ev = sweep(&mut p, &c, r, 1.0, 0.0, 0.8);
        let passed: Vec<usize> = ev
            .iter()
            .filter_map(|e| match e {
                ExerciseEvent::GatePassed { gate } => Some(*gate),
                _ => None,
            })
            .collect();
        assert_eq!(passed, vec![0, 1]);
        assert_eq!(p.next_gate, 2);
        assert!(ev.contains(&ExerciseEvent::ArcCompleted { arc: 0 }));
        // One path per goal, each in range all along.
        assert_eq!(p.path_scores.len(), 2);
        assert!(
            p.path_scores.iter().all(|s| *s > 99.0),
            "{:?}",
            p.path_scores
        );
    }

    #[test]
    fn goals_count_the_start_and_the_path_timer_restarts_at_every_goal() {
        let c = Course::generate(&CourseParams::front_sweep(), 3).expect("valid");
        let mut p = Progress::new(&c);
        assert_eq!(p.goals_met(), 1);
        let r = c.gates[0].radius;
        let (g0, g1) = (c.gates[0].angle, c.gates[1].angle);
        sweep(&mut p, &c, r, 1.0, 0.0, g0 + 0.01);
        assert_eq!(p.goals_met(), 2);
        // The timer restarted at the gate: only the sweep past it counts.
        let first = p.completed_path_time;
        assert!(first > 10.0, "{first}");
        assert!(p.path_time < 0.1 * first, "{} after {first}", p.path_time);
        // Along the arc the range ends at the pole top: lifted over the
        // next gate's poles, the bucket is out of range.
        sweep(&mut p, &c, r, 3.0, g0 + 0.01, (g0 + g1) / 2.0);
        assert!(
            p.path_out > 0.9 * p.path_time,
            "{} of {}",
            p.path_out,
            p.path_time
        );
    }

    #[test]
    fn a_path_that_changes_arc_may_lift_over_the_poles_and_stay_in_range() {
        let c = Course::generate(&CourseParams::front_sweep(), 3).expect("valid");
        let mut p = Progress::new(&c);
        // Arc 0 done (gates 0 and 1); gate 2 is alone on arc 1.
        sweep(
            &mut p,
            &c,
            c.gates[0].radius,
            1.0,
            0.0,
            c.gates[1].angle + 0.05,
        );
        assert_eq!(p.next_gate, 2);
        let r = c.gates[2].radius;
        sweep(
            &mut p,
            &c,
            r,
            3.5,
            c.gates[1].angle + 0.05,
            c.gates[2].angle + 0.15,
        );
        assert_eq!(p.path_out, 0.0);
        // Above the lift's headroom it is out of range.
        let top = c.tallest_pole();
        sweep(
            &mut p,
            &c,
            r,
            top + LIFT_HEADROOM + 0.2,
            c.gates[2].angle + 0.15,
            c.gates[2].angle + 0.2,
        );
        assert!(p.path_out > 0.0);
    }

    #[test]
    fn passing_a_gate_met_before_an_arc_restart_is_no_new_goal_and_the_path_runs_on() {
        let c = Course::generate(&CourseParams::front_sweep(), 3).expect("valid");
        let mut p = Progress::new(&c);
        let r = c.gates[0].radius;
        let (g0, g1) = (c.gates[0].angle, c.gates[1].angle);
        // Gate 0, then over gate 1's poles: a miss restarts arc 0.
        sweep(&mut p, &c, r, 1.0, 0.0, g0 + 0.02);
        let ev = sweep(&mut p, &c, r, 3.0, g0 + 0.02, g1 + 0.02);
        assert!(ev
            .iter()
            .any(|e| matches!(e, ExerciseEvent::ArcRestarted { arc: 0, .. })));
        assert_eq!((p.next_gate, p.goals_met(), p.path_scores.len()), (0, 2, 1));
        // Back before gate 0 and through both gates: gate 0 again is no
        // goal, and one path (to gate 1) ends, timed from gate 0's pass.
        sweep(&mut p, &c, r, 1.0, g1 + 0.02, 0.0);
        let before = p.path_time;
        let ev = sweep(&mut p, &c, r, 1.0, 0.0, g1 + 0.02);
        let paths = ev
            .iter()
            .filter(|e| matches!(e, ExerciseEvent::PathCompleted { .. }))
            .count();
        assert_eq!(paths, 1, "{ev:?}");
        assert_eq!((p.goals_met(), p.path_scores.len()), (3, 2));
        assert!(p.completed_path_time > before, "the path's time ran on");
    }

    #[test]
    fn passing_over_the_gate_restarts_the_arc() {
        let c = Course::generate(&CourseParams::front_sweep(), 3).expect("valid");
        let mut p = Progress::new(&c);
        let r = c.gates[0].radius;
        let ev = sweep(&mut p, &c, r, 3.0, 0.0, c.gates[0].angle + 0.05);
        assert!(matches!(
            ev[0],
            ExerciseEvent::ArcRestarted {
                arc: 0,
                expected_gate: 0
            }
        ));
        assert_eq!(p.restarts, 1);
        assert_eq!(p.goals_met(), 1);
    }

    /// Guards the range's and the window's floor: real goals are met with
    /// the teeth down to the ground, and a low bucket is in range
    /// (docs/SIMULATOR.md, "how a real session starts, and the path
    /// range's floor").
    #[test]
    fn a_bucket_low_at_the_ground_passes_the_gate_and_stays_in_range() {
        let c = Course::generate(&CourseParams::front_sweep(), 3).expect("valid");
        let mut p = Progress::new(&c);
        let r = c.gates[0].radius;
        let ev = sweep(&mut p, &c, r, 0.05, 0.0, c.gates[0].angle + 0.01);
        assert!(
            ev.contains(&ExerciseEvent::GatePassed { gate: 0 }),
            "{ev:?}"
        );
        assert_eq!(p.path_scores, vec![100.0]);
        assert_eq!(p.total_out, 0.0);
    }

    /// Guards Vortex's path timers at a restart: the cut-off path's time
    /// out of range is forgotten, and the total grows only when a goal is
    /// met (docs/SIMULATOR.md, "what an arc restart does to the path
    /// timers").
    #[test]
    fn an_arc_restart_discards_the_time_out_of_range_of_the_path_it_cuts_off() {
        let c = Course::generate(&CourseParams::front_sweep(), 3).expect("valid");
        let mut p = Progress::new(&c);
        let r = c.gates[0].radius;
        let g0 = c.gates[0].angle;
        // 20 s beside the gates' band, then 20 s over the first gate's
        // poles: out of range all along, and the crossing restarts arc 0.
        sweep(&mut p, &c, r + c.params.gap, 1.0, 0.0, g0 - 0.05);
        let ev = sweep(&mut p, &c, r, 3.0, g0 - 0.05, g0 + 0.0005);
        assert!(ev
            .iter()
            .any(|e| matches!(e, ExerciseEvent::ArcRestarted { arc: 0, .. })));
        assert!(p.path_time > 39.0, "the path's time runs on");
        assert!(p.path_out < 0.5, "{} s out of range kept", p.path_out);
        assert_eq!(p.total_out, 0.0, "no goal met yet");
        // Back (no pass the wrong way) and through the gate in range.
        sweep(&mut p, &c, r, 1.0, g0 + 0.0005, 0.0);
        sweep(&mut p, &c, r, 1.0, 0.0, g0 + 0.01);
        assert_eq!(p.goals_met(), 2);
        assert!(p.total_out < 0.5 && p.total_out > 0.0, "{}", p.total_out);
        assert!(p.path_scores[0] > 99.0, "{:?}", p.path_scores);
    }

    #[test]
    fn wrong_direction_does_not_pass() {
        let c = Course::generate(&CourseParams::front_sweep(), 3).expect("valid");
        let mut p = Progress::new(&c);
        let ev = sweep(&mut p, &c, c.gates[0].radius, 1.0, 0.8, 0.0);
        assert!(ev
            .iter()
            .all(|e| !matches!(e, ExerciseEvent::GatePassed { .. })));
    }
}

#[cfg(test)]
#[path = "exercise_finish_tests.rs"]
mod finish_tests;

#[cfg(test)]
#[path = "exercise_reach_tests.rs"]
mod reach_tests;
