//! A gate of the Arc Swipe course, and the three measures every rule of the
//! exercise reads it by.
//!
//! Two kinds (docs/SIMULATOR.md, "Reach gates"):
//! - a **swing** gate (every gate of the default course): two poles on the
//!   radial line at its angle, `gap/2` either side of its radius; the
//!   bucket passes between them by swinging along the arc, across the
//!   gate's radial plane;
//! - a **reach** gate: two poles side by side along the arc, on the
//!   circle of the gate's radius, `gap/2` of arc either side of its angle;
//!   the bucket passes between them by moving out ([`GateKind::ReachOut`])
//!   or in ([`GateKind::ReachIn`]) across that circle — the move the real
//!   sessions' low paths 2, 8 and 10 make (their track pressures show the
//!   reach changing and the swing hardly at all).
//!
//! The measures are the same words for both kinds, so the exercise's rules
//! (pass, miss, skip, path range) are written once: [`Gate::side`] (where
//! the teeth are across the gate's line, in the direction of passing),
//! [`Gate::off_centre`] (how far from the gate's centre along its line) and
//! [`Gate::crossed`].

use serde::{Deserialize, Serialize};

use crate::sim::course::wrap_angle;

/// How a gate is passed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GateKind {
    /// By swinging along the arc across the gate's radial plane (poles on
    /// the radial line).
    #[default]
    Swing,
    /// By moving the bucket out, across the circle of the gate's radius
    /// (poles side by side along the arc).
    ReachOut,
    /// By moving the bucket in, across the circle of the gate's radius.
    ReachIn,
}

impl GateKind {
    /// Whether it is a swing gate (what a course JSON leaves unsaid).
    pub fn is_swing(&self) -> bool {
        *self == Self::Swing
    }

    /// Direction of passing across the gate's circle: +1 out, −1 in, 0 for
    /// a swing gate (which is passed along the arc).
    pub fn radial_sign(self) -> f64 {
        match self {
            Self::Swing => 0.0,
            Self::ReachOut => 1.0,
            Self::ReachIn => -1.0,
        }
    }
}

/// One gate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Gate {
    /// Index in passing order.
    pub index: usize,
    /// Arc it belongs to.
    pub arc: usize,
    /// Polar angle of the gate's centre, rad (world): a swing gate's
    /// radial plane.
    pub angle: f64,
    /// Distance of the gate's centre from the swing axis, m: a reach
    /// gate's circle.
    pub radius: f64,
    /// Pole height (top of the pole, where the ball rests), m.
    pub pole_height: f64,
    /// Bottom of the band an operator aims through, m (copied from the
    /// course parameters; no rule: [`crate::sim::CourseParams::corridor_low`]).
    pub corridor_low: f64,
    /// Positions of the two pole bases (x, y), m, world: a swing gate's
    /// inner then outer; a reach gate's trailing one (on the radial line
    /// of the gate before it) then its leading one.
    pub poles: [[f64; 2]; 2],
    /// How it is passed; left out of the JSON for a swing gate.
    #[serde(default, skip_serializing_if = "GateKind::is_swing")]
    pub kind: GateKind,
}

/// Largest change of [`Gate::side`] in one step that is still a crossing
/// (rad for a swing gate, m for a reach gate): a swing gate's side jumps
/// by 2π at the back of the machine, which is no crossing, while the teeth
/// move a few centimetres a step.
const CROSSING_JUMP: f64 = 0.5;

impl Gate {
    /// Where the teeth at polar angle `phi` (rad, world) and radius `r` (m)
    /// are across the gate's line, in its direction of passing: negative
    /// before, zero or positive after. A swing gate's in rad (angle from its
    /// radial plane times its arc's direction `arc_direction`, +1 toward
    /// increasing angle); a reach gate's in m (distance beyond its circle,
    /// outward for [`GateKind::ReachOut`]).
    pub fn side(&self, phi: f64, r: f64, arc_direction: f64) -> f64 {
        match self.kind {
            GateKind::Swing => wrap_angle(phi - self.angle) * arc_direction,
            kind => (r - self.radius) * kind.radial_sign(),
        }
    }

    /// Distance of the teeth from the gate's centre along its line, m: a
    /// swing gate's radially (`|r − radius|`), a reach gate's along its
    /// circle (arc length at its radius). Its poles stand at `gap/2`.
    pub fn off_centre(&self, phi: f64, r: f64) -> f64 {
        match self.kind {
            GateKind::Swing => (r - self.radius).abs(),
            _ => wrap_angle(phi - self.angle).abs() * self.radius,
        }
    }

    /// Whether one step from side `before` to side `after` ([`Gate::side`])
    /// crosses the gate's line in its direction of passing.
    pub fn crossed(before: f64, after: f64) -> bool {
        before < 0.0 && after >= 0.0 && after - before < CROSSING_JUMP
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gate(kind: GateKind) -> Gate {
        Gate {
            index: 0,
            arc: 0,
            angle: 0.5,
            radius: 7.0,
            pole_height: 2.0,
            corridor_low: 0.3,
            poles: [[0.0; 2]; 2],
            kind,
        }
    }

    #[test]
    fn a_swing_gate_is_crossed_along_the_arc_and_a_reach_gate_across_its_circle() {
        let swing = gate(GateKind::Swing);
        assert!(swing.side(0.4, 7.0, 1.0) < 0.0 && swing.side(0.6, 7.0, 1.0) > 0.0);
        assert!(swing.side(0.6, 7.0, -1.0) < 0.0, "an arc running back");
        assert_eq!(swing.off_centre(0.9, 8.0), 1.0);
        let out = gate(GateKind::ReachOut);
        assert_eq!(
            (out.side(0.5, 6.5, 1.0), out.side(0.5, 7.25, 1.0)),
            (-0.5, 0.25)
        );
        let inward = gate(GateKind::ReachIn);
        assert_eq!(inward.side(0.5, 6.5, 1.0), 0.5, "inside is past it");
        // Along its circle: 0.1 rad at 7 m is 0.7 m, at any reach.
        assert!((out.off_centre(0.6, 5.0) - 0.7).abs() < 1e-12);
        assert!((out.off_centre(0.4, 9.0) - 0.7).abs() < 1e-12);
    }

    #[test]
    fn a_jump_at_the_back_of_the_machine_is_no_crossing() {
        assert!(Gate::crossed(-0.01, 0.02));
        assert!(!Gate::crossed(-3.1, 3.1));
        assert!(!Gate::crossed(0.01, 0.02), "already past");
        assert!(!Gate::crossed(-0.02, -0.01), "not yet");
    }

    #[test]
    fn a_swing_gate_leaves_its_kind_out_of_the_json_and_a_reach_gate_names_it() {
        let json = serde_json::to_string(&gate(GateKind::Swing)).expect("json");
        assert!(!json.contains("kind"), "{json}");
        let json = serde_json::to_string(&gate(GateKind::ReachIn)).expect("json");
        assert!(json.contains(r#""kind":"reach_in""#), "{json}");
        let back: Gate = serde_json::from_str(&json).expect("parse");
        assert_eq!(back.kind, GateKind::ReachIn);
    }
}
