//! The four track ground pressures Vortex reports (`Tracks Ground Pressure
//! Front Left`, … `Rear Right`), from the machine's pose: so that our own
//! sessions can be read by the code that reads the real course's bearings
//! (`vortex::bearing`; docs/SIMULATOR.md, "Reach gates" and "Read in
//! session 37").
//!
//! Model: the machine's weight, at its centre of mass, on a rigid
//! undercarriage standing on four equal springs at the tracks' corners
//! (±[`TRACK_HALF_LENGTH`], ±[`TRACK_HALF_GAUGE`]). The statics of four
//! equal springs under a rigid plate put each corner's load at `W/4 · (1 ±
//! x/a ± y/b)`, so the load shifts the bearing code reads are exactly
//! `(front − rear) / W = x/a` and `(left − right) / W = y/b`: the centre
//! of mass, scaled by the support. The bucket is taken to touch nothing
//! (the bearing code uses only samples with the bucket up), and a corner
//! may go negative (no tipping is modelled: the pressures are a reading,
//! not a force on the machine). Vortex's own split is not known: its
//! shifts' ellipse is longer front to rear than side to side, ours the
//! other way, which is why the bearing code fits each file's own ellipse.
//!
//! Frames: world, z up, the machine facing +x at swing 0, +y to its left;
//! loads in newtons.

use crate::sim::kinematics::{arm_plane, JointAngles};
use crate::sim::machine::{Body, SHAPES, UNDERCARRIAGE_MASS};

/// Half the length of a track's ground contact, m (the track box's).
pub const TRACK_HALF_LENGTH: f64 = 2.225;
/// Half the distance between the tracks' centre lines, m.
pub const TRACK_HALF_GAUGE: f64 = 1.295;
/// Gravity, m/s².
const G: f64 = 9.81;

/// Horizontal centre of mass of the whole machine (undercarriage, house
/// and arm), world (x, y), m, and its total mass, kg.
pub fn centre_of_mass(q: &JointAngles) -> ([f64; 2], f64) {
    let arm = arm_plane(q);
    let theta = [q[1], q[1] + q[2], q[1] + q[2] + q[3]];
    let pivots = [arm.boom_foot, arm.stick_pivot, arm.bucket_pivot];
    // Each box's centre in the house frame (x forward, y left).
    let in_house = |body: Body, c: [f64; 3]| -> Option<[f64; 2]> {
        let link = match body {
            Body::Undercarriage => return None,
            Body::House => return Some([c[0], c[1]]),
            Body::Boom => 0,
            Body::Stick => 1,
            Body::Bucket => 2,
        };
        // Arm boxes lie in the link's frame, its +x along the link in the
        // arm's vertical plane (+z across it, up at θ = 0).
        let (sin, cos) = theta[link].sin_cos();
        Some([pivots[link].x + c[0] * cos - c[2] * sin, c[1]])
    };
    let (s, c) = q[0].sin_cos();
    let mut moment = [0.0; 2];
    let mut mass = UNDERCARRIAGE_MASS;
    for shape in SHAPES.iter().filter(|b| b.mass > 0.0) {
        if let Some([x, y]) = in_house(shape.body, shape.center) {
            moment[0] += shape.mass * (x * c - y * s);
            moment[1] += shape.mass * (x * s + y * c);
            mass += shape.mass;
        }
    }
    ([moment[0] / mass, moment[1] / mass], mass)
}

/// The four track ground pressures, N: front left, front right, rear
/// left, rear right (Vortex's column order), for joint angles `q`.
pub fn track_pressures(q: &JointAngles) -> [f64; 4] {
    let ([x, y], mass) = centre_of_mass(q);
    let (fx, ly) = (x / TRACK_HALF_LENGTH, y / TRACK_HALF_GAUGE);
    let quarter = mass * G / 4.0;
    [
        quarter * (1.0 + fx + ly),
        quarter * (1.0 + fx - ly),
        quarter * (1.0 - fx + ly),
        quarter * (1.0 - fx - ly),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::machine::LINK_MASSES;

    #[test]
    fn the_pressures_carry_the_whole_weight_and_shift_toward_the_arm() {
        let total = UNDERCARRIAGE_MASS + LINK_MASSES.iter().sum::<f64>();
        // Arm out and level, bucket up: ahead of the counterweight.
        let out = [0.0, 0.2, -1.0, -0.5];
        let p = track_pressures(&out);
        assert!((p.iter().sum::<f64>() - total * G).abs() < 1e-6 * total);
        let shift = |p: [f64; 4]| {
            let w: f64 = p.iter().sum();
            [
                (p[0] + p[1] - p[2] - p[3]) / w,
                (p[0] + p[2] - p[1] - p[3]) / w,
            ]
        };
        let ahead = shift(p);
        assert!(ahead[0] > 0.0, "front-heavy: {ahead:?}");
        // The cab sits left of the centre line: a little left-heavy.
        assert!(ahead[1] > 0.0 && ahead[1] < 0.05, "{ahead:?}");
        // Swung a quarter turn left: the shift turns with it.
        let left = shift(track_pressures(&[
            std::f64::consts::FRAC_PI_2,
            0.2,
            -1.0,
            -0.5,
        ]));
        assert!(left[1] > 0.0 && left[0].abs() < ahead[0] / 2.0, "{left:?}");
        // The farther the reach, the stronger the shift.
        let far = shift(track_pressures(&[0.0, 0.2, -0.8, -0.3]));
        assert!(far[0] > ahead[0], "{far:?} vs {ahead:?}");
    }

    /// Guards the model against the physics: the centre of mass it puts
    /// the pressures at is the one rapier's bodies have (each link's mass
    /// at its own centre of mass, posed), within a millimetre, in the poses
    /// a session passes through.
    #[test]
    fn the_centre_of_mass_is_the_physics_one() {
        use crate::sim::world::World;
        use crate::sim::{Course, CourseParams, Sim, SimConfig};
        let config = SimConfig::default();
        let course = Course::generate(&CourseParams::default(), 1).expect("valid");
        let mut world = World::new(&course, &config);
        let mut sim = Sim::new(config.clone(), 1).expect("valid");
        let mut op =
            crate::operators::ScriptedOperator::new(crate::operators::Style::Smooth, sim.course());
        for step in 0..3000 {
            let sp = op.act_in(&sim);
            sim.step(&sp);
            if step % 500 != 0 {
                continue;
            }
            // Put the physics world in the session's pose: drive its joints
            // there and let it settle.
            let q: [f64; 4] = std::array::from_fn(|i| sim.output().joints[i].angle);
            for _ in 0..240 {
                world.drive(&q, &[0.0; 4], &config.servo_gains);
                world.step();
            }
            let state = world.joint_state();
            let q_world: [f64; 4] = std::array::from_fn(|i| state[i].0);
            let frames = world.arm_frames();
            let mut moment = [0.0; 2];
            let mut mass = UNDERCARRIAGE_MASS;
            for (link, inertia) in world.link_inertia().iter().enumerate() {
                let com = frames.poses[link] * inertia.local_com;
                moment[0] += inertia.mass * com.x;
                moment[1] += inertia.mass * com.y;
                mass += inertia.mass;
            }
            let ([x, y], m) = centre_of_mass(&q_world);
            assert!((m - mass).abs() < 1.0, "mass {m} vs {mass}");
            let (px, py) = (moment[0] / mass, moment[1] / mass);
            assert!(
                (x - px).abs() < 1e-3 && (y - py).abs() < 1e-3,
                "step {step}: ({x}, {y}) vs physics ({px}, {py})"
            );
        }
    }

    #[test]
    fn the_centre_of_mass_of_a_folded_arm_lies_near_the_swing_axis() {
        // The counterweight balances a folded arm: the centre of mass stays
        // within the tracks, well inside any reach the course asks for.
        let ([x, y], _) = centre_of_mass(&[0.0, 0.5, -2.4, -1.5]);
        assert!(x.abs() < 0.6 && y.abs() < 0.2, "({x}, {y})");
    }
}
