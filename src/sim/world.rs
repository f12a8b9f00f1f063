//! The physics world of one session: rapier bodies of the machine and the
//! course, and everything excavator-specific that reads them (poses,
//! contacts, tilts). The only module besides `machine` and `course` that
//! touches rapier types; it hands nalgebra values to the rest.

use nalgebra::{Matrix3, Point3, Vector3};
use rapier3d::prelude::*;
use serde::{Deserialize, Serialize};

use crate::sim::convert::{point_from, pose_from, vec_from};
use crate::sim::course::Course;
use crate::sim::loads::{ArmFrames, LinkInertia};
use crate::sim::machine::{tag, Part, BUCKET_LENGTH};
use crate::sim::multibody::{self, MachineHandles};
use crate::sim::props::{self, CourseHandles};
use crate::sim::SimConfig;

/// Physics steps run at construction to let the props settle.
const SETTLE_STEPS: usize = 90;

/// A body whose pose is streamed for rendering.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", content = "index", rename_all = "snake_case")]
pub enum BodyId {
    /// Upper structure.
    House,
    /// Boom.
    Boom,
    /// Stick.
    Stick,
    /// Bucket.
    Bucket,
    /// Pole `i`.
    Pole(usize),
    /// Ball `i`.
    Ball(usize),
}

/// World pose of a body: position (m) and unit quaternion `[x, y, z, w]`,
/// in f32, the precision the physics runs at.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BodyPose {
    /// Which body.
    pub body: BodyId,
    /// Position of the body frame origin, world, m.
    pub position: [f32; 3],
    /// Orientation, unit quaternion `[x, y, z, w]`.
    pub rotation: [f32; 4],
}

/// Contacts of one step relevant to infractions.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ContactReport {
    /// Bit `i` set: a machine part touches pole `i` (any part of it: post,
    /// base plate or seat). A course has at most 64 gates, 128 poles.
    pub poles: u128,
    /// Whether the bucket or stick touches the machine's own body.
    pub equipment: bool,
    /// Whether a machine part other than the tracks touches the ground.
    pub ground: bool,
    /// Largest contact impulse of such a part with the ground this step, N·s.
    pub ground_impulse: f64,
}

/// The rapier world with the machine and course in it.
pub struct World {
    physics: PhysicsWorld,
    /// Machine handles.
    pub machine: MachineHandles,
    /// Course handles.
    pub course: CourseHandles,
    inertia: [LinkInertia; 4],
    stick_bucket_colliders: Vec<ColliderHandle>,
    /// Every collider of the machine, with its part.
    machine_colliders: Vec<(ColliderHandle, Part)>,
}

/// The collider of a pair that is not `me`.
fn other(p: &ContactPair, me: ColliderHandle) -> ColliderHandle {
    if p.collider1 == me {
        p.collider2
    } else {
        p.collider1
    }
}

fn part_of(colliders: &ColliderSet, h: ColliderHandle) -> Option<Part> {
    let t = colliders.get(h)?.user_data;
    (tag::kind(t) == tag::PART)
        .then(|| Part::ALL.get(tag::index(t)).copied())
        .flatten()
}

impl World {
    /// Build the machine at its initial joints and the course, as `config`
    /// says (step, solver iterations, actuator limits).
    pub fn new(course_desc: &Course, config: &SimConfig) -> Self {
        let dt = config.dt;
        let mut physics = PhysicsWorld::new();
        physics.gravity = Vector::new(0.0, 0.0, -crate::sim::loads::GRAVITY as f32);
        physics.integration_parameters.dt = dt as f32;
        physics.integration_parameters.num_solver_iterations = config.solver_iterations;
        let q0 = &config.initial_joints;
        let machine = multibody::build(&mut physics, q0, &config.hydraulics.max_torque);
        let course = props::build(&mut physics, course_desc);
        let inertia = machine.links.map(|h| {
            let mp = &physics.bodies[h].mass_properties().local_mprops;
            let inv = vec_from(mp.inv_principal_inertia);
            let principal = Vector3::new(
                1.0 / inv.x.max(1e-12),
                1.0 / inv.y.max(1e-12),
                1.0 / inv.z.max(1e-12),
            );
            let frame = pose_from(&Pose::from_parts(
                Vector::ZERO,
                mp.principal_inertia_local_frame,
            ));
            let r = frame.rotation.to_rotation_matrix();
            LinkInertia {
                mass: 1.0 / f64::from(mp.inv_mass).max(1e-12),
                local_com: point_from(mp.local_com),
                local_inertia: r.matrix()
                    * Matrix3::from_diagonal(&principal)
                    * r.matrix().transpose(),
            }
        });
        let stick_bucket_colliders = [machine.links[2], machine.links[3]]
            .iter()
            .flat_map(|h| physics.bodies[*h].colliders().to_vec())
            .collect();
        let machine_colliders = std::iter::once(machine.undercarriage)
            .chain(machine.links)
            .flat_map(|h| physics.bodies[h].colliders().to_vec())
            .filter_map(|c| part_of(&physics.colliders, c).map(|part| (c, part)))
            .collect();
        let mut w = Self {
            physics,
            machine,
            course,
            inertia,
            stick_bucket_colliders,
            machine_colliders,
        };
        w.settle(q0);
        w
    }

    /// Let the props come to rest on the ground before the session starts,
    /// then put them to sleep: they are spawned touching the ground, and a
    /// body that wakes before its ground contact exists would fall and
    /// bounce. Deterministic, and not part of the session's time.
    fn settle(&mut self, q0: &[f64; 4]) {
        for b in self.course.poles.iter().chain(&self.course.balls) {
            self.physics.wake_up(*b, true);
        }
        let hold = [(400.0, 40.0); 4];
        for _ in 0..SETTLE_STEPS {
            multibody::drive(&mut self.physics, &self.machine, q0, &[0.0; 4], &hold);
            self.physics.step();
        }
        for b in self.course.poles.iter().chain(&self.course.balls) {
            if let Some(rb) = self.physics.bodies.get_mut(*b) {
                rb.set_linvel(Vector::ZERO, false);
                rb.set_angvel(Vector::ZERO, false);
                rb.sleep();
            }
        }
    }

    /// Advance the physics by one step.
    pub fn step(&mut self) {
        self.physics.step();
    }

    /// Joint coordinate (rad) and speed (rad/s) of swing, boom, stick, bucket.
    pub fn joint_state(&self) -> [(f64, f64); 4] {
        multibody::joint_state(&self.physics, &self.machine)
    }

    /// Servo the joints toward `target` at feed-forward `speed`.
    pub fn drive(&mut self, target: &[f64; 4], speed: &[f64; 4], gains: &[(f64, f64); 4]) {
        multibody::drive(&mut self.physics, &self.machine, target, speed, gains);
    }

    /// Mass properties of house, boom, stick, bucket.
    pub fn link_inertia(&self) -> &[LinkInertia; 4] {
        &self.inertia
    }

    /// Joint axes, pivots and link poses, world frame.
    pub fn arm_frames(&self) -> ArmFrames {
        let poses = self
            .machine
            .links
            .map(|h| pose_from(self.physics.bodies[h].position()));
        // Each link's frame origin is its joint pivot; arm joints turn about
        // the link's −y, the swing about world z.
        let axes = [0, 1, 2, 3].map(|i| {
            if i == 0 {
                Vector3::z()
            } else {
                poses[i].rotation * -Vector3::y()
            }
        });
        let pivots = poses.map(|p| Point3::from(p.translation.vector));
        ArmFrames {
            axes,
            pivots,
            poses,
        }
    }

    /// Bucket teeth position, world, m.
    pub fn tip(&self) -> Point3<f64> {
        let pose = pose_from(self.physics.bodies[self.machine.links[3]].position());
        pose * Point3::new(BUCKET_LENGTH, 0.0, 0.0)
    }

    /// Absolute bucket angle in the arm plane (pivot → teeth), rad from horizontal.
    pub fn bucket_angle(&self) -> f64 {
        let pose = pose_from(self.physics.bodies[self.machine.links[3]].position());
        let d = pose.rotation * Vector3::x();
        d.z.atan2(d.x.hypot(d.y))
    }

    /// Tilt of pole `i`'s axis from vertical, rad (0 for no such pole).
    pub fn pole_tilt(&self, i: usize) -> f64 {
        let Some(rb) = self
            .course
            .poles
            .get(i)
            .and_then(|h| self.physics.bodies.get(*h))
        else {
            return 0.0;
        };
        let up = pose_from(rb.position()).rotation * Vector3::z();
        up.z.clamp(-1.0, 1.0).acos()
    }

    /// Ball `i`'s centre, world, m (the origin for no such ball).
    pub fn ball_position(&self, i: usize) -> Point3<f64> {
        self.course
            .balls
            .get(i)
            .and_then(|h| self.physics.bodies.get(*h))
            .map_or_else(Point3::origin, |rb| point_from(rb.translation()))
    }

    /// Whether pole `i` and ball `i` are asleep (a missing one counts as
    /// awake, so it is never skipped).
    pub fn props_asleep(&self, i: usize) -> (bool, bool) {
        let asleep = |hs: &[RigidBodyHandle]| {
            hs.get(i)
                .and_then(|h| self.physics.bodies.get(*h))
                .is_some_and(|rb| rb.is_sleeping())
        };
        (asleep(&self.course.poles), asleep(&self.course.balls))
    }

    /// Ball centre positions, world, m.
    pub fn ball_positions(&self) -> impl Iterator<Item = Point3<f64>> + '_ {
        (0..self.course.balls.len()).map(|i| self.ball_position(i))
    }

    /// Machine contacts relevant to infractions, in one pass over the
    /// machine's own colliders' contact pairs (a handful), not over every
    /// pair of the world: the props' resting pairs with the ground are many
    /// and never matter.
    pub fn contacts(&self) -> ContactReport {
        let colliders = &self.physics.colliders;
        let mut r = ContactReport::default();
        for &(c, part) in &self.machine_colliders {
            let stick_or_bucket = self.stick_bucket_colliders.contains(&c);
            for p in self.physics.contact_pairs_with(c) {
                let Some(t) = colliders.get(other(p, c)).map(|o| o.user_data) else {
                    continue;
                };
                match tag::kind(t) {
                    tag::POLE if tag::index(t) < 128 && p.has_any_active_contact() => {
                        r.poles |= 1 << tag::index(t);
                    }
                    tag::GROUND if part != Part::Undercarriage && p.has_any_active_contact() => {
                        r.ground = true;
                        r.ground_impulse =
                            r.ground_impulse.max(f64::from(p.total_impulse_magnitude()));
                    }
                    tag::PART
                        if stick_or_bucket
                            && Part::ALL
                                .get(tag::index(t))
                                .is_some_and(|o| o.is_own_body())
                            && p.has_any_active_contact() =>
                    {
                        r.equipment = true;
                    }
                    _ => {}
                }
            }
        }
        r
    }

    /// Poses of every moving body, for rendering.
    pub fn body_poses(&self, out: &mut Vec<BodyPose>) {
        out.clear();
        let ids = [BodyId::House, BodyId::Boom, BodyId::Stick, BodyId::Bucket];
        let mut push = |body: BodyId, h: RigidBodyHandle| {
            let p = self.physics.bodies[h].position();
            let q = p.rotation;
            out.push(BodyPose {
                body,
                position: [p.translation.x, p.translation.y, p.translation.z],
                rotation: [q.x, q.y, q.z, q.w],
            });
        };
        for (id, h) in ids.iter().zip(self.machine.links) {
            push(*id, h);
        }
        for (i, h) in self.course.poles.iter().enumerate() {
            push(BodyId::Pole(i), *h);
        }
        for (i, h) in self.course.balls.iter().enumerate() {
            push(BodyId::Ball(i), *h);
        }
    }

    /// Number of bodies rapier is currently simulating (awake).
    pub fn awake_bodies(&self) -> usize {
        self.physics.active_bodies().count()
    }
}

impl Clone for World {
    /// A deep copy that continues bit for bit like the original: every
    /// stateful set (bodies, colliders, joints, islands, broad and narrow
    /// phase with their contact caches) is cloned; the pipelines hold only
    /// scratch buffers and start fresh.
    fn clone(&self) -> Self {
        let p = &self.physics;
        let physics = PhysicsWorld {
            gravity: p.gravity,
            integration_parameters: p.integration_parameters,
            physics_pipeline: PhysicsPipeline::new(),
            collision_pipeline: CollisionPipeline::new(),
            islands: p.islands.clone(),
            broad_phase: p.broad_phase.clone(),
            narrow_phase: p.narrow_phase.clone(),
            bodies: p.bodies.clone(),
            colliders: p.colliders.clone(),
            impulse_joints: p.impulse_joints.clone(),
            multibody_joints: p.multibody_joints.clone(),
            soft_bodies: p.soft_bodies.clone(),
            ccd_solver: p.ccd_solver.clone(),
        };
        Self {
            physics,
            machine: self.machine.clone(),
            course: self.course.clone(),
            inertia: self.inertia.clone(),
            stick_bucket_colliders: self.stick_bucket_colliders.clone(),
            machine_colliders: self.machine_colliders.clone(),
        }
    }
}
