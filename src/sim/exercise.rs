//! Arc Swipe progress: which gate is next, gate passes and misses, arc
//! restarts and the path-range timers. Pure: it reads the bucket teeth
//! position each step and nothing else.
//!
//! Rules:
//! - gates are taken in order; the teeth pass gate `g` when they cross its
//!   radial plane in the arc's direction with radius strictly between the
//!   poles (pole radius included) and height inside `[corridor_low,
//!   pole_height]`;
//! - crossing the expected gate's plane outside that window but within
//!   [`NEAR_GATE`] of the poles is a miss, and passing a later gate of the
//!   same arc first is a skip: either restarts the arc (the next gate is the
//!   arc's first again);
//! - `Exercise Number of goals met` counts distinct gates passed;
//! - a path is one arc. It starts when the previous one ends. Its range is
//!   engaged once its first gate is passed: from then until its last gate,
//!   time with the teeth outside the next gate's radial band (`gap/2` around
//!   its radius) or height corridor is time out of range. A completed path
//!   scores `100 · (1 − out / engaged)`; `Average score per path` is the mean
//!   over completed paths, 0 while none is complete.

use serde::{Deserialize, Serialize};

use crate::sim::course::Course;

/// Radial distance outside the poles within which crossing a gate plane is
/// a miss rather than unrelated motion, m.
pub const NEAR_GATE: f64 = 1.5;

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
    /// The last gate of an arc was passed.
    ArcCompleted {
        /// Arc index.
        arc: usize,
        /// The path score of that arc, 0…100.
        path_score: f64,
    },
    /// Every arc is complete.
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
    /// Whether the current path's range is engaged.
    pub engaged: bool,
    /// Time since the current path started, s.
    pub path_time: f64,
    /// Engaged time of the current path, s.
    pub engaged_time: f64,
    /// Time out of range in the current path, s.
    pub path_out: f64,
    /// Time out of range over all paths, s.
    pub total_out: f64,
    /// Paths started so far.
    pub paths_started: u32,
    /// Scores of completed paths.
    pub path_scores: Vec<f64>,
    /// Summed durations of completed paths, s.
    pub completed_path_time: f64,
    prev_tip: Option<[f64; 3]>,
}

fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let mut x = (a + std::f64::consts::PI) % t;
    if x < 0.0 {
        x += t;
    }
    x - std::f64::consts::PI
}

impl Progress {
    /// Fresh progress for `course`.
    pub fn new(course: &Course) -> Self {
        Self {
            next_gate: 0,
            met: vec![false; course.gates.len()],
            restarts: 0,
            engaged: false,
            path_time: 0.0,
            engaged_time: 0.0,
            path_out: 0.0,
            total_out: 0.0,
            paths_started: 1,
            path_scores: Vec::new(),
            completed_path_time: 0.0,
            prev_tip: None,
        }
    }

    /// Whether every gate has been passed in order.
    pub fn complete(&self, course: &Course) -> bool {
        self.next_gate >= course.gates.len()
    }

    /// Distinct gates passed.
    pub fn goals_met(&self) -> usize {
        self.met.iter().filter(|m| **m).count()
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
        if self.engaged_time > 0.0 {
            100.0 * (1.0 - self.path_out / self.engaged_time)
        } else {
            100.0
        }
    }

    /// Signed angular position of the teeth relative to gate `g`'s plane, in
    /// the direction of travel of its arc (negative before, positive after).
    fn side(course: &Course, g: usize, tip: &[f64; 3]) -> f64 {
        let gate = &course.gates[g];
        wrap(tip[1].atan2(tip[0]) - gate.angle) * course.arc_direction[gate.arc]
    }

    fn in_window(course: &Course, g: usize, r: f64, z: f64) -> bool {
        let gate = &course.gates[g];
        let half = course.params.gap / 2.0 - course.params.pole_radius;
        (r - gate.radius).abs() < half && z >= gate.corridor_low && z <= gate.pole_height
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
        if self.engaged {
            self.engaged_time += dt;
            let gate = &course.gates[self.next_gate];
            let in_band = (r - gate.radius).abs() <= course.params.gap / 2.0
                && z >= gate.corridor_low
                && z <= gate.pole_height;
            if !in_band {
                self.path_out += dt;
                self.total_out += dt;
            }
        }

        let Some(prev) = self.prev_tip.replace(*tip) else {
            return;
        };
        let crossed = |g: usize| {
            let (a, b) = (Self::side(course, g, &prev), Self::side(course, g, tip));
            a < 0.0 && b >= 0.0 && b - a < 0.5
        };
        let g = self.next_gate;
        let arc = course.gates[g].arc;
        if crossed(g) {
            if Self::in_window(course, g, r, z) {
                self.pass(course, g, events);
            } else if (r - course.gates[g].radius).abs() < course.params.gap / 2.0 + NEAR_GATE {
                self.restart(course, arc, g, events);
            }
            return;
        }
        let skipped = (g + 1..course.arc_gates(arc).end)
            .any(|later| crossed(later) && Self::in_window(course, later, r, z));
        if skipped {
            self.restart(course, arc, g, events);
        }
    }

    fn pass(&mut self, course: &Course, g: usize, events: &mut Vec<ExerciseEvent>) {
        self.met[g] = true;
        events.push(ExerciseEvent::GatePassed { gate: g });
        let arc = course.gates[g].arc;
        let range = course.arc_gates(arc);
        if g == range.start {
            self.engaged = true;
        }
        self.next_gate = g + 1;
        if self.next_gate == range.end {
            let path_score = self.current_path_score();
            self.path_scores.push(path_score);
            self.completed_path_time += self.path_time;
            events.push(ExerciseEvent::ArcCompleted { arc, path_score });
            self.engaged = false;
            self.path_time = 0.0;
            self.engaged_time = 0.0;
            self.path_out = 0.0;
            if self.complete(course) {
                events.push(ExerciseEvent::ExerciseCompleted);
            } else {
                self.paths_started += 1;
            }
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
        self.next_gate = course.arc_gates(arc).start;
        self.engaged = false;
        self.path_time = 0.0;
        self.engaged_time = 0.0;
        self.path_out = 0.0;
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
        let c = Course::generate(&CourseParams::default(), 3).expect("valid");
        let mut p = Progress::new(&c);
        let r = c.gates[0].radius;
        let ev = sweep(&mut p, &c, r, 1.0, -1.7, 0.1);
        let passed: Vec<usize> = ev
            .iter()
            .filter_map(|e| match e {
                ExerciseEvent::GatePassed { gate } => Some(*gate),
                _ => None,
            })
            .collect();
        assert_eq!(passed, vec![0, 1, 2, 3, 4, 5]);
        assert_eq!(p.next_gate, 6);
        assert_eq!(p.path_scores.len(), 1);
        assert!(p.path_scores[0] > 99.0);
    }

    #[test]
    fn passing_over_the_gate_restarts_the_arc() {
        let c = Course::generate(&CourseParams::default(), 3).expect("valid");
        let mut p = Progress::new(&c);
        let r = c.gates[0].radius;
        let ev = sweep(&mut p, &c, r, 3.0, -1.7, c.gates[0].angle + 0.05);
        assert!(matches!(
            ev[0],
            ExerciseEvent::ArcRestarted {
                arc: 0,
                expected_gate: 0
            }
        ));
        assert_eq!(p.restarts, 1);
        assert_eq!(p.goals_met(), 0);
    }

    #[test]
    fn wrong_direction_does_not_pass() {
        let c = Course::generate(&CourseParams::default(), 3).expect("valid");
        let mut p = Progress::new(&c);
        let ev = sweep(&mut p, &c, c.gates[0].radius, 1.0, 0.1, -1.7);
        assert!(ev
            .iter()
            .all(|e| !matches!(e, ExerciseEvent::GatePassed { .. })));
    }
}
