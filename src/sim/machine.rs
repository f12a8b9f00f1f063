//! The 20-tonne class hydraulic excavator: dimensions, masses, joint ranges,
//! and its construction as a rapier multibody.
//!
//! Frames: world z up, origin at the undercarriage centre on the ground, the
//! machine faces +x at swing 0. Every arm link's body frame sits at its
//! proximal pivot with +x along the link (pivot → next pivot), so at zero
//! joint coordinates the whole arm points straight forward.
//!
//! | part | size (L × W × H, m) | mass (kg) | joint | range |
//! |---|---|---|---|---|
//! | undercarriage (tracks + frame) | 4.45 × 3.19 × 1.05 | 6,700 (fixed) | — | static in Arc Swipe |
//! | house (deck, engine hood) | 3.00 × 2.80 × 0.95 | 7,500 | swing about z at 1.05 m | unlimited |
//! | counterweight | 0.70 × 2.80 × 1.05 | 4,300 | (house) | |
//! | cab | 1.00 × 0.95 × 1.60 | 500 | (house) | |
//! | boom | 5.70 pivot to pivot | 1,950 | foot at (0.55, 0, 2.10) m | −40° … +60° |
//! | stick | 2.90 pivot to pivot | 950 | boom tip | −155° … −40° rel. boom |
//! | bucket (≈ 1 m³) | 1.50 pivot to teeth, 1.20 wide | 850 | stick tip | −110° … +65° rel. stick |
//!
//! Total ≈ 22.7 t. Maximum reach at ground level (teeth on z = 0, stick
//! extended to its limit, bucket in line with the foot–tip line) is 9.95 m
//! from the swing axis; maximum reach at any height is 10.19 m (both from
//! [`crate::sim::kinematics`], checked against the simulated machine in tests).

use rapier3d::prelude::*;

use crate::sim::convert::vec_to;

/// Boom length, boom foot pivot to stick pivot, m.
pub const BOOM_LENGTH: f64 = 5.7;
/// Stick length, stick pivot to bucket pivot, m.
pub const STICK_LENGTH: f64 = 2.9;
/// Bucket length, bucket pivot to teeth, m.
pub const BUCKET_LENGTH: f64 = 1.5;
/// Bucket width (lateral), m.
pub const BUCKET_WIDTH: f64 = 1.2;
/// Height of the swing bearing above ground, m.
pub const SWING_HEIGHT: f64 = 1.05;
/// Boom foot pivot in the house frame rotated to world at swing 0 (x, y, z),
/// world z included, m.
pub const BOOM_FOOT: [f64; 3] = [0.55, 0.0, 2.10];

/// Joint ranges `[min, max]`, rad, for swing (unlimited), boom, stick, bucket.
pub const JOINT_LIMITS: [[f64; 2]; 4] = [
    [f64::NEG_INFINITY, f64::INFINITY],
    [-0.698, 1.047],
    [-2.705, -0.698],
    [-1.920, 1.134],
];

/// Link masses, kg: house (deck + counterweight + cab), boom, stick, bucket.
pub const LINK_MASSES: [f64; 4] = [12_300.0, 1_950.0, 950.0, 850.0];
/// Distance of each arm link's centre of mass from its proximal pivot along
/// the link, m (boom, stick, bucket).
pub const LINK_COM: [f64; 3] = [2.85, 1.45, 0.60];

/// Functions in setpoint order.
pub const FUNCTIONS: [&str; 4] = ["swing", "boom", "stick", "bucket"];

/// Which machine part a collider belongs to (its `user_data` tag).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Part {
    /// Tracks and carbody frame.
    Undercarriage,
    /// Upper deck and engine hood.
    House,
    /// Operator cab.
    Cab,
    /// Counterweight.
    Counterweight,
    /// Boom.
    Boom,
    /// Stick (arm).
    Stick,
    /// Bucket.
    Bucket,
}

impl Part {
    /// Every part, in tag order.
    pub const ALL: [Part; 7] = [
        Part::Undercarriage,
        Part::House,
        Part::Cab,
        Part::Counterweight,
        Part::Boom,
        Part::Stick,
        Part::Bucket,
    ];
    /// Parts of the machine's own body that the bucket or stick must not hit.
    pub fn is_own_body(self) -> bool {
        matches!(
            self,
            Part::Undercarriage | Part::House | Part::Cab | Part::Counterweight
        )
    }
}

/// Collider `user_data` tags: high 64 bits the kind, low bits an index.
pub mod tag {
    /// Ground plane.
    pub const GROUND: u128 = 1 << 64;
    /// Machine part; low bits index [`super::Part::ALL`].
    pub const PART: u128 = 2 << 64;
    /// Pole; low bits the pole index.
    pub const POLE: u128 = 3 << 64;
    /// Ball; low bits the ball index (equal to its pole's).
    pub const BALL: u128 = 4 << 64;
    /// Kind bits of a tag.
    pub fn kind(t: u128) -> u128 {
        t & !((1u128 << 64) - 1)
    }
    /// Index bits of a tag.
    pub fn index(t: u128) -> usize {
        (t & ((1u128 << 64) - 1)) as usize
    }
}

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

/// Which body a shape belongs to: the fixed undercarriage or one of the
/// four links (house, boom, stick, bucket).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Body {
    /// Fixed undercarriage (world frame).
    Undercarriage,
    /// Upper structure.
    House,
    /// Boom.
    Boom,
    /// Stick.
    Stick,
    /// Bucket.
    Bucket,
}

/// One collision box of the machine, in its body's frame.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PartBox {
    /// Which part it is.
    pub part: Part,
    /// Which body carries it.
    pub body: Body,
    /// Half extents along the body's x, y, z, m.
    pub half_extents: [f64; 3],
    /// Box centre in the body frame, m.
    pub center: [f64; 3],
    /// Mass carried by this box, kg (0 on the fixed undercarriage).
    pub mass: f64,
}

const fn pbox(
    part: Part,
    body: Body,
    half_extents: [f64; 3],
    center: [f64; 3],
    mass: f64,
) -> PartBox {
    PartBox {
        part,
        body,
        half_extents,
        center,
        mass,
    }
}

/// Every collision box of the machine: what the physics collides and what
/// the HUD draws. Arm link boxes run from their pivot along +x.
pub const SHAPES: [PartBox; 9] = [
    pbox(
        Part::Undercarriage,
        Body::Undercarriage,
        [2.225, 0.30, 0.45],
        [0.0, -1.295, 0.45],
        0.0,
    ),
    pbox(
        Part::Undercarriage,
        Body::Undercarriage,
        [2.225, 0.30, 0.45],
        [0.0, 1.295, 0.45],
        0.0,
    ),
    pbox(
        Part::Undercarriage,
        Body::Undercarriage,
        [1.4, 1.0, 0.175],
        [0.0, 0.0, 0.725],
        0.0,
    ),
    pbox(
        Part::House,
        Body::House,
        [1.5, 1.4, 0.475],
        [-0.35, 0.0, 0.475],
        7_500.0,
    ),
    pbox(
        Part::Counterweight,
        Body::House,
        [0.35, 1.4, 0.525],
        [-2.2, 0.0, 0.575],
        4_300.0,
    ),
    pbox(
        Part::Cab,
        Body::House,
        [0.5, 0.475, 0.8],
        [0.55, 0.85, 1.75],
        500.0,
    ),
    pbox(
        Part::Boom,
        Body::Boom,
        [BOOM_LENGTH / 2.0, 0.3, 0.35],
        [BOOM_LENGTH / 2.0, 0.0, 0.0],
        LINK_MASSES[1],
    ),
    pbox(
        Part::Stick,
        Body::Stick,
        [STICK_LENGTH / 2.0, 0.2, 0.25],
        [STICK_LENGTH / 2.0, 0.0, 0.0],
        LINK_MASSES[2],
    ),
    // Bucket shell from just past the pivot to just short of the teeth.
    pbox(
        Part::Bucket,
        Body::Bucket,
        [BUCKET_LENGTH / 2.0 - 0.1, BUCKET_WIDTH / 2.0, 0.3],
        [BUCKET_LENGTH / 2.0 + 0.05, 0.0, 0.0],
        LINK_MASSES[3],
    ),
];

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
