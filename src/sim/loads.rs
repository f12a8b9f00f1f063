//! Actuator loads from the simulated poses: the torque each hydraulic
//! actuator must apply to its joint. Pure nalgebra code.
//!
//! rapier's multibody motors do not report their impulses, so the load is
//! computed from the bodies' real poses and masses: for joint `i` with world
//! axis `a` through pivot `p`, and the set `D` of bodies distal to it,
//!
//! `τ_i = −a · Σ_{b∈D} (c_b − p) × m_b g  +  I_i α_i`,
//!
//! where `I_i = Σ_{b∈D} (aᵀ I_b a + m_b |(c_b − p)_⊥|²)` is the distal
//! inertia about the axis and `α_i` the joint's angular acceleration over the
//! step. Gravity is exact; the inertial term neglects Coriolis and coupling
//! terms (small at excavator speeds, and absent when a function holds still).

use nalgebra::{Isometry3, Matrix3, Point3, Vector3};

/// Gravity, m/s².
pub const GRAVITY: f64 = 9.81;

/// Mass properties of one link, in its body frame.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkInertia {
    /// Mass, kg.
    pub mass: f64,
    /// Centre of mass in the body frame, m.
    pub local_com: Point3<f64>,
    /// Inertia tensor about the centre of mass, in the body frame, kg·m².
    pub local_inertia: Matrix3<f64>,
}

/// Axis (world, unit) and pivot (world, m) of each joint, and each link's
/// world pose, for house, boom, stick, bucket.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmFrames {
    /// Unit joint axes in world coordinates.
    pub axes: [Vector3<f64>; 4],
    /// Joint pivots in world coordinates, m.
    pub pivots: [Point3<f64>; 4],
    /// World poses of the four links.
    pub poses: [Isometry3<f64>; 4],
}

/// Torque each actuator applies to its joint (N·m, about the joint axis),
/// for joint accelerations `alpha` (rad/s²).
pub fn actuator_torques(
    frames: &ArmFrames,
    links: &[LinkInertia; 4],
    alpha: &[f64; 4],
) -> [f64; 4] {
    let g = Vector3::new(0.0, 0.0, -GRAVITY);
    let mut out = [0.0; 4];
    for (i, slot) in out.iter_mut().enumerate() {
        let a = frames.axes[i];
        let p = frames.pivots[i];
        let mut gravity_torque = 0.0;
        let mut inertia = 0.0;
        for (b, link) in links.iter().enumerate().skip(i) {
            let pose = &frames.poses[b];
            let c = pose * link.local_com;
            let r = c - p;
            gravity_torque += a.dot(&r.cross(&(g * link.mass)));
            let rot = pose.rotation.to_rotation_matrix();
            let world_inertia = rot.matrix() * link.local_inertia * rot.matrix().transpose();
            let r_perp = r - a * r.dot(&a);
            inertia += a.dot(&(world_inertia * a)) + link.mass * r_perp.norm_squared();
        }
        *slot = -gravity_torque + inertia * alpha[i];
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point_mass(m: f64, x: f64) -> LinkInertia {
        LinkInertia {
            mass: m,
            local_com: Point3::new(x, 0.0, 0.0),
            local_inertia: Matrix3::zeros(),
        }
    }

    #[test]
    fn horizontal_point_mass_needs_m_g_r() {
        // Four links stacked at the origin; only the last carries mass 100 kg
        // at 2 m along +x, and joint 3's axis is −y (positive raises).
        let frames = ArmFrames {
            axes: [Vector3::z(), -Vector3::y(), -Vector3::y(), -Vector3::y()],
            pivots: [Point3::origin(); 4],
            poses: [Isometry3::identity(); 4],
        };
        let links = [
            point_mass(0.0, 0.0),
            point_mass(0.0, 0.0),
            point_mass(0.0, 0.0),
            point_mass(100.0, 2.0),
        ];
        let t = actuator_torques(&frames, &links, &[0.0; 4]);
        assert!(t[0].abs() < 1e-9, "a vertical axis carries no gravity load");
        assert!((t[3] - 100.0 * GRAVITY * 2.0).abs() < 1e-6, "{}", t[3]);
        // Accelerating adds m r² α.
        let t = actuator_torques(&frames, &links, &[1.0, 0.0, 0.0, 0.5]);
        assert!((t[0] - 400.0).abs() < 1e-6);
        assert!((t[3] - (100.0 * GRAVITY * 2.0 + 200.0)).abs() < 1e-6);
    }
}
