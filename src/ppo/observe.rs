//! What a policy sees: the observation vector and the goal rule, one
//! function each for training, evaluation and driving a live session (from
//! a simulator output or a protocol `state` frame alike).

use serde::{Deserialize, Serialize};

use crate::sim::course::Course;
use crate::sim::{BodyId, BodyPose, JointState};

/// The observation vector.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObsKind {
    /// The paper's 19 (Table 3, as its code builds it): world positions
    /// (m) of the house, boom and stick frames and the bucket teeth (12),
    /// the four joint speeds (rad/s), the speeds (m/s) of the boom and
    /// stick frames and the teeth over the last action (3).
    Paper,
    /// `paper` and the goal relative to the teeth, world, m (22).
    Goal,
    /// `goal` and the pacing guide relative to the teeth, world, m (25):
    /// where the scripted expert riding along would have the teeth now
    /// ([`crate::operators::ScriptedOperator::carrot`]; the teeth
    /// themselves until it takes the sticks) — the ghost of a racing
    /// game's time trial, shown to the policy (docs/PPO.md, "The pacing
    /// guide").
    Ghost,
}

crate::choices::named_choices!(ObsKind { Paper => "paper", Goal => "goal", Ghost => "ghost" });

impl ObsKind {
    /// The observation's width.
    pub fn width(self) -> usize {
        match self {
            ObsKind::Paper => 19,
            ObsKind::Goal => 22,
            ObsKind::Ghost => 25,
        }
    }
}

/// When a goal counts as reached.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GoalRule {
    /// The paper's: the teeth come within `goal_radius` of the gate's
    /// centre, from any side ([`GoalTracker`]).
    #[default]
    Ball,
    /// The exercise's: the session passes the gate (through the corridor
    /// between its poles, in order, as `Exercise Number of goals met`
    /// counts); the goal is the session's next gate, which an arc restart
    /// sends back to the arc's first.
    Gates,
}

crate::choices::named_choices!(GoalRule { Ball => "ball", Gates => "gates" });

/// Gate `g`'s centre, world, m: between its poles, halfway up the corridor.
pub fn gate_centre(course: &Course, g: usize) -> [f64; 3] {
    let gate = &course.gates[g];
    [
        gate.radius * gate.angle.cos(),
        gate.radius * gate.angle.sin(),
        (gate.corridor_low + gate.pole_height) / 2.0,
    ]
}

/// The `gates` rule's goal, world, m: the centre of the session's
/// `next_gate`; once every gate is passed, the finish on a course with one
/// (its centre, at half the set-down height: the final path ends with the
/// bucket set down there), else the last gate's centre.
pub fn gates_goal(course: &Course, next_gate: usize) -> [f64; 3] {
    if next_gate >= course.gates.len() {
        if let Some(f) = course.finish() {
            return f.aim();
        }
    }
    gate_centre(course, next_gate.min(course.gates.len().saturating_sub(1)))
}

/// The boom and stick frame origins and the teeth, world, m: the points
/// whose speeds the observation carries.
pub fn tracked_points(bodies: &[BodyPose], tip: [f64; 3]) -> [[f64; 3]; 3] {
    [
        body_position(bodies, BodyId::Boom),
        body_position(bodies, BodyId::Stick),
        tip,
    ]
}

fn body_position(bodies: &[BodyPose], id: BodyId) -> [f64; 3] {
    bodies
        .iter()
        .find(|b| b.body == id)
        .map_or([0.0; 3], |b| b.position.map(f64::from))
}

/// What an observation is made of: one simulator output (or one `state`
/// frame of the live protocol), the tracked points one action earlier, and
/// the current goal.
#[derive(Debug, Clone, Copy)]
pub struct ObsInput<'a> {
    /// Pose of every moving body, world.
    pub bodies: &'a [BodyPose],
    /// Swing, boom, stick, bucket.
    pub joints: &'a [JointState; 4],
    /// Bucket teeth, world, m.
    pub tip: [f64; 3],
    /// [`tracked_points`] one action earlier.
    pub prev: [[f64; 3]; 3],
    /// Time since `prev`, s.
    pub dt: f64,
    /// The current goal, world, m.
    pub goal: [f64; 3],
    /// The pacing guide, world, m (read by `ghost` only).
    pub ghost: [f64; 3],
}

/// The observation vector of `kind` ([`ObsKind`] says what is in it). The
/// one function for training, evaluation and driving a live session.
pub fn observation(kind: ObsKind, o: &ObsInput<'_>) -> Vec<f64> {
    let now = tracked_points(o.bodies, o.tip);
    let mut v = Vec::with_capacity(kind.width());
    v.extend_from_slice(&body_position(o.bodies, BodyId::House));
    for p in &now {
        v.extend_from_slice(p);
    }
    v.extend(o.joints.iter().map(|j| j.speed));
    let dt = o.dt.max(1e-6);
    for (p, q) in now.iter().zip(&o.prev) {
        v.push(dist(p, q) / dt);
    }
    if matches!(kind, ObsKind::Goal | ObsKind::Ghost) {
        v.extend((0..3).map(|k| o.goal[k] - o.tip[k]));
    }
    if kind == ObsKind::Ghost {
        v.extend((0..3).map(|k| o.ghost[k] - o.tip[k]));
    }
    v
}

/// Which goal is next: the paper's rule, a goal counts within `radius` of
/// the teeth and the next becomes the target.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct GoalTracker {
    /// Goals reached so far.
    pub reached: usize,
}

impl GoalTracker {
    /// The current goal's position (the last goal once all are reached).
    pub fn goal(&self, course: &Course) -> [f64; 3] {
        gate_centre(
            course,
            self.reached.min(course.gates.len().saturating_sub(1)),
        )
    }

    /// The distance from the teeth to the current goal, m, counting it as
    /// reached when within `radius`.
    pub fn update(&mut self, course: &Course, tip: &[f64; 3], radius: f64) -> f64 {
        let d = dist(&self.goal(course), tip);
        if d < radius && self.reached < course.gates.len() {
            self.reached += 1;
        }
        d
    }

    /// Whether every goal is reached.
    pub fn done(&self, course: &Course) -> bool {
        self.reached >= course.gates.len()
    }
}

/// Euclidean distance, m.
pub(crate) fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_observation_is_as_wide_as_its_kind_says() {
        for kind in [ObsKind::Paper, ObsKind::Goal, ObsKind::Ghost] {
            let o = ObsInput {
                bodies: &[],
                joints: &[JointState::default(); 4],
                tip: [0.0; 3],
                prev: [[0.0; 3]; 3],
                dt: 1.0,
                goal: [1.0; 3],
                ghost: [2.0; 3],
            };
            let v = observation(kind, &o);
            assert_eq!(v.len(), kind.width(), "{kind:?}");
            if kind == ObsKind::Ghost {
                assert_eq!(&v[19..], &[1.0, 1.0, 1.0, 2.0, 2.0, 2.0]);
            }
        }
    }

    #[test]
    fn the_goal_tracker_moves_on_within_its_radius() {
        let course = Course::generate(&crate::sim::CourseParams::default(), 1).expect("course");
        let mut g = GoalTracker::default();
        let first = g.goal(&course);
        let far = [first[0] + 5.0, first[1], first[2]];
        assert!((g.update(&course, &far, 1.0) - 5.0).abs() < 1e-9);
        assert_eq!(g.reached, 0);
        g.update(&course, &first, 1.0);
        assert_eq!(g.reached, 1);
        assert_ne!(g.goal(&course), first);
    }
}
