//! Forward and inverse kinematics of the excavator arm, in nalgebra (f64).
//!
//! Frames: the world is z-up, the undercarriage centre on the ground is the
//! origin and the machine faces +x at swing angle 0. The arm moves in the
//! house's vertical plane; in that plane `r` is the horizontal distance from
//! the swing axis and `z` the height above ground, both in metres.
//!
//! Joint coordinates `q = [swing, boom, stick, bucket]` (rad) are the rapier
//! multibody joint coordinates: swing about world +z, then boom, stick and
//! bucket about the house's −y axis, each relative to its parent, so positive
//! boom raises the boom and the link directions in the plane are
//! `θ_boom = q1`, `θ_stick = q1 + q2`, `θ_bucket = q1 + q2 + q3` (from
//! horizontal, positive up).

use nalgebra::{Point3, Vector2, Vector3};

use crate::sim::machine::{BOOM_FOOT, BOOM_LENGTH, BUCKET_LENGTH, STICK_LENGTH};

/// Joint coordinates `[swing, boom, stick, bucket]`, radians.
pub type JointAngles = [f64; 4];

/// Positions of the arm's pivots and the bucket tip in the arm plane
/// (`r` horizontal from the swing axis, `z` above ground), metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmPlanePose {
    /// Boom foot pivot.
    pub boom_foot: Vector2<f64>,
    /// Boom tip = stick pivot.
    pub stick_pivot: Vector2<f64>,
    /// Stick tip = bucket pivot.
    pub bucket_pivot: Vector2<f64>,
    /// Bucket tip (teeth).
    pub tip: Vector2<f64>,
    /// Absolute bucket direction in the plane (pivot → tip), rad from horizontal.
    pub bucket_angle: f64,
}

fn dir(theta: f64) -> Vector2<f64> {
    Vector2::new(theta.cos(), theta.sin())
}

/// Forward kinematics in the arm plane for boom, stick and bucket angles.
pub fn arm_plane(q: &JointAngles) -> ArmPlanePose {
    let foot = Vector2::new(BOOM_FOOT[0], BOOM_FOOT[2]);
    let t1 = q[1];
    let t2 = t1 + q[2];
    let t3 = t2 + q[3];
    let stick_pivot = foot + dir(t1) * BOOM_LENGTH;
    let bucket_pivot = stick_pivot + dir(t2) * STICK_LENGTH;
    let tip = bucket_pivot + dir(t3) * BUCKET_LENGTH;
    ArmPlanePose {
        boom_foot: foot,
        stick_pivot,
        bucket_pivot,
        tip,
        bucket_angle: t3,
    }
}

/// World position of the bucket tip for joint angles `q`, metres.
pub fn tip_world(q: &JointAngles) -> Point3<f64> {
    let p = arm_plane(q);
    let (s, c) = q[0].sin_cos();
    // The boom foot is on the house's centre line (y = 0 in the house frame).
    Point3::new(p.tip.x * c, p.tip.x * s, p.tip.y)
}

/// Cylindrical coordinates `(r, φ, z)` of a world point about the swing axis.
pub fn cylindrical(p: &Vector3<f64>) -> (f64, f64, f64) {
    (p.x.hypot(p.y), p.y.atan2(p.x), p.z)
}

/// Inverse kinematics in the arm plane: boom and stick angles that put the
/// bucket pivot at `pivot` (r, z), elbow up (stick folded below the boom
/// line, the only configuration an excavator has). `None` when unreachable.
pub fn solve_boom_stick(pivot: Vector2<f64>) -> Option<(f64, f64)> {
    let foot = Vector2::new(BOOM_FOOT[0], BOOM_FOOT[2]);
    let d = pivot - foot;
    let dist2 = d.norm_squared();
    let (a, b) = (BOOM_LENGTH, STICK_LENGTH);
    let cos_k = (dist2 - a * a - b * b) / (2.0 * a * b);
    if !(-1.0..=1.0).contains(&cos_k) {
        return None;
    }
    // Stick relative angle is negative (folded downward).
    let q2 = -cos_k.acos();
    let q1 = d.y.atan2(d.x) - (b * q2.sin()).atan2(a + b * q2.cos());
    Some((q1, q2))
}

/// Full arm IK: joint angles `[boom, stick, bucket]` that put the tip at
/// `tip` (r, z) with absolute bucket angle `bucket_angle` (rad, from
/// horizontal). `None` when the bucket pivot is out of reach.
pub fn solve_arm(tip: Vector2<f64>, bucket_angle: f64) -> Option<[f64; 3]> {
    let pivot = tip - dir(bucket_angle) * BUCKET_LENGTH;
    let (q1, q2) = solve_boom_stick(pivot)?;
    Some([q1, q2, bucket_angle - q1 - q2])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ik_inverts_fk() {
        let q = [0.3, 0.4, -1.5, -0.9];
        let p = arm_plane(&q);
        let sol = solve_arm(p.tip, p.bucket_angle).expect("reachable");
        assert!((sol[0] - q[1]).abs() < 1e-9);
        assert!((sol[1] - q[2]).abs() < 1e-9);
        assert!((sol[2] - q[3]).abs() < 1e-9);
    }

    #[test]
    fn unreachable_point_is_none() {
        assert!(solve_boom_stick(Vector2::new(30.0, 0.0)).is_none());
    }

    #[test]
    fn tip_world_follows_swing() {
        let q = [std::f64::consts::FRAC_PI_2, 0.0, -1.0, -1.0];
        let t = tip_world(&q);
        assert!(t.x.abs() < 1e-9 && t.y > 5.0);
    }
}
