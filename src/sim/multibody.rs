//! The machine of `sim::machine` built as a rapier multibody: links, joint
//! motors, collision groups, and reading joints back. With `sim::props`,
//! `sim::world` and `sim::convert`, the only code that touches rapier.

use rapier3d::prelude::*;

use crate::sim::convert::vec_to;
use crate::sim::machine::*;

/// Handles of the machine inside the physics world.
#[derive(Debug, Clone)]
pub struct MachineHandles {
    /// The fixed undercarriage (multibody root).
    pub undercarriage: RigidBodyHandle,
    /// House, boom, stick, bucket bodies.
    pub links: [RigidBodyHandle; 4],
    /// Swing, boom, stick, bucket joints.
    pub joints: [MultibodyJointHandle; 4],
}

/// Collision groups: which collider families can touch. Pairs that can
/// never matter (the house on its own undercarriage, the house and the
/// ground, adjacent links) are filtered out before the narrow phase.
pub mod groups {
    use rapier3d::prelude::{Group, InteractionGroups, InteractionTestMode};

    /// Undercarriage (tracks, carbody).
    pub const UNDER: Group = Group::GROUP_1;
    /// House, cab, counterweight.
    pub const BODY: Group = Group::GROUP_2;
    /// Boom.
    pub const BOOM: Group = Group::GROUP_3;
    /// Stick and bucket.
    pub const TOOL: Group = Group::GROUP_4;
    /// The ground.
    pub const GROUND: Group = Group::GROUP_5;
    /// Poles and balls.
    pub const PROPS: Group = Group::GROUP_6;

    /// Groups of a collider family.
    pub fn of(member: Group) -> InteractionGroups {
        let filter = match member {
            m if m == UNDER => BOOM.union(TOOL).union(PROPS),
            m if m == BODY => TOOL.union(PROPS),
            m if m == BOOM => UNDER.union(TOOL).union(GROUND).union(PROPS),
            m if m == TOOL => UNDER.union(BODY).union(BOOM).union(GROUND).union(PROPS),
            m if m == GROUND => BOOM.union(TOOL).union(PROPS),
            _ => Group::ALL,
        };
        InteractionGroups::new(member, filter, InteractionTestMode::And)
    }
}

fn part_collider(part: Part, shape: ColliderBuilder, mass: f64) -> ColliderBuilder {
    let idx = Part::ALL.iter().position(|p| *p == part).unwrap_or(0) as u128;
    let group = match part {
        Part::Undercarriage => groups::UNDER,
        Part::House | Part::Cab | Part::Counterweight => groups::BODY,
        Part::Boom => groups::BOOM,
        Part::Stick | Part::Bucket => groups::TOOL,
    };
    shape
        .mass(mass as f32)
        .friction(0.6)
        .collision_groups(groups::of(group))
        .user_data(tag::PART | idx)
}

fn box_at(hx: f64, hy: f64, hz: f64, center: [f64; 3]) -> ColliderBuilder {
    ColliderBuilder::cuboid(hx as f32, hy as f32, hz as f32).translation(vec_to(&center.into()))
}

/// A link body whose frame is at `origin` with zero rotation.
fn link_body(origin: [f64; 3]) -> RigidBodyBuilder {
    RigidBodyBuilder::dynamic()
        .translation(vec_to(&origin.into()))
        .can_sleep(false)
        // Hydraulic oil and seals damp link motion; this also keeps the
        // stiff multibody well behaved at 60 Hz.
        .angular_damping(0.5)
}

/// Build the machine at joint coordinates `q0` (rad) into the world.
pub fn build(
    world: &mut PhysicsWorld,
    q0: &[f64; 4],
    motor_max_torque: &[f64; 4],
) -> MachineHandles {
    let under = world.insert_body(RigidBodyBuilder::fixed());
    let foot = [BOOM_FOOT[0], BOOM_FOOT[1], BOOM_FOOT[2]];
    // House frame on the swing axis at the bearing height; each arm link's
    // frame at its proximal pivot, the arm straight ahead.
    let house = world.insert_body(link_body([0.0, 0.0, SWING_HEIGHT]));
    let boom = world.insert_body(link_body(foot));
    let stick = world.insert_body(link_body([foot[0] + BOOM_LENGTH, 0.0, foot[2]]));
    let bucket = world.insert_body(link_body([
        foot[0] + BOOM_LENGTH + STICK_LENGTH,
        0.0,
        foot[2],
    ]));
    for b in &SHAPES {
        let body = match b.body {
            Body::Undercarriage => under,
            Body::House => house,
            Body::Boom => boom,
            Body::Stick => stick,
            Body::Bucket => bucket,
        };
        let [hx, hy, hz] = b.half_extents;
        world.insert_collider(
            part_collider(b.part, box_at(hx, hy, hz, b.center), b.mass),
            Some(body),
        );
    }

    let arm_axis = Vector::NEG_Y;
    let mk = |axis: Vector, a1: [f64; 3], limits: [f64; 2], max_torque: f64| {
        let mut j = RevoluteJointBuilder::new(axis)
            .local_anchor1(vec_to(&a1.into()))
            .local_anchor2(Vector::ZERO)
            .contacts_enabled(false)
            .motor_max_force(max_torque as f32);
        if limits[0].is_finite() {
            j = j.limits([limits[0] as f32, limits[1] as f32]);
        }
        j.build()
    };
    let joint_defs = [
        (
            under,
            house,
            mk(
                Vector::Z,
                [0.0, 0.0, SWING_HEIGHT],
                JOINT_LIMITS[0],
                motor_max_torque[0],
            ),
        ),
        (
            house,
            boom,
            mk(
                arm_axis,
                [foot[0], foot[1], foot[2] - SWING_HEIGHT],
                JOINT_LIMITS[1],
                motor_max_torque[1],
            ),
        ),
        (
            boom,
            stick,
            mk(
                arm_axis,
                [BOOM_LENGTH, 0.0, 0.0],
                JOINT_LIMITS[2],
                motor_max_torque[2],
            ),
        ),
        (
            stick,
            bucket,
            mk(
                arm_axis,
                [STICK_LENGTH, 0.0, 0.0],
                JOINT_LIMITS[3],
                motor_max_torque[3],
            ),
        ),
    ];
    let mut joints = Vec::with_capacity(4);
    for (b1, b2, j) in joint_defs {
        // Insertion only fails for a cycle or a second parent, which this
        // fixed chain cannot produce.
        let h = world
            .insert_multibody_joint(b1, b2, j)
            .expect("a serial chain is a valid multibody");
        joints.push(h);
    }
    let joints = [joints[0], joints[1], joints[2], joints[3]];
    let handles = MachineHandles {
        undercarriage: under,
        links: [house, boom, stick, bucket],
        joints,
    };
    set_configuration(world, &handles, q0);
    handles
}

/// Teleport the arm to joint coordinates `q` (rad), at rest.
pub fn set_configuration(world: &mut PhysicsWorld, m: &MachineHandles, q: &[f64; 4]) {
    let current = joint_state(world, m);
    if let Some((mb, _)) = world.multibody_joints.get_mut(m.joints[0]) {
        // Settle the root's degrees of freedom (a fixed root has none) before
        // displacing the four joints.
        mb.forward_kinematics(&world.bodies, true);
        let mut disp = vec![0.0f32; mb.ndofs()];
        let offset = disp.len().saturating_sub(4);
        for i in 0..4 {
            if let Some(d) = disp.get_mut(offset + i) {
                *d = (q[i] - current[i].0) as f32;
            }
        }
        mb.apply_displacements(&disp);
        mb.generalized_velocity_mut().fill(0.0);
        mb.forward_kinematics(&world.bodies, true);
        mb.update_rigid_bodies(&mut world.bodies, true);
    }
}

/// Joint coordinate (rad) and speed (rad/s) of each function.
pub fn joint_state(world: &PhysicsWorld, m: &MachineHandles) -> [(f64, f64); 4] {
    let mut out = [(0.0, 0.0); 4];
    for (i, h) in m.joints.iter().enumerate() {
        if let Some((mb, link_id)) = world.multibody_joints.get(*h) {
            if let Some(link) = mb.link(link_id) {
                let angle = link.joint().coords()[3];
                let vel = mb.joint_velocity(link);
                let speed = if vel.is_empty() { 0.0 } else { vel[0] };
                out[i] = (f64::from(angle), f64::from(speed));
            }
        }
    }
    out
}

/// Servo each joint toward `target` (rad) at feed-forward speed `speed`
/// (rad/s), with `stiffness` (1/s²) and `damping` (1/s) per joint.
pub fn drive(
    world: &mut PhysicsWorld,
    m: &MachineHandles,
    target: &[f64; 4],
    speed: &[f64; 4],
    gains: &[(f64, f64); 4],
) {
    for (i, h) in m.joints.iter().enumerate() {
        if let Some((mb, link_id)) = world.multibody_joints.get_mut(*h) {
            if let Some(link) = mb.link_mut(link_id) {
                link.joint.data.set_motor(
                    JointAxis::AngX,
                    target[i] as f32,
                    speed[i] as f32,
                    gains[i].0 as f32,
                    gains[i].1 as f32,
                );
            }
        }
    }
}
