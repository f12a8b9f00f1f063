//! The one place where rapier's glam-based f32 math meets our nalgebra f64
//! math. Everything outside `sim::machine`, `sim::course` and `sim::world`
//! works in nalgebra.

use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion, Vector3};
use rapier3d::math::{Pose, Rotation, Vector};

/// rapier vector (f32) → nalgebra vector (f64).
pub fn vec_from(v: Vector) -> Vector3<f64> {
    Vector3::new(f64::from(v.x), f64::from(v.y), f64::from(v.z))
}

/// rapier vector (f32) → nalgebra point (f64).
pub fn point_from(v: Vector) -> Point3<f64> {
    Point3::from(vec_from(v))
}

/// nalgebra vector (f64) → rapier vector (f32). Narrowing is intended: the
/// physics runs in f32.
pub fn vec_to(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x as f32, v.y as f32, v.z as f32)
}

/// rapier pose (f32) → nalgebra isometry (f64).
pub fn pose_from(p: &Pose) -> Isometry3<f64> {
    let q = p.rotation;
    let rot = UnitQuaternion::from_quaternion(Quaternion::new(
        f64::from(q.w),
        f64::from(q.x),
        f64::from(q.y),
        f64::from(q.z),
    ));
    Isometry3::from_parts(Translation3::from(vec_from(p.translation)), rot)
}

/// A pose from a translation and a rotation about world z (rad).
pub fn pose_to(translation: &Vector3<f64>, yaw: f64) -> Pose {
    Pose::from_parts(
        vec_to(translation),
        Rotation::from_axis_angle(Vector::Z, yaw as f32),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_round_trip() {
        let p = pose_to(&Vector3::new(1.0, 2.0, 3.0), 0.5);
        let iso = pose_from(&p);
        assert!((iso.translation.vector - Vector3::new(1.0, 2.0, 3.0)).norm() < 1e-6);
        assert!((iso.rotation.euler_angles().2 - 0.5).abs() < 1e-6);
    }
}
