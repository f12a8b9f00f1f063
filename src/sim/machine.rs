//! The 20-tonne class hydraulic excavator as data: dimensions, masses,
//! joint ranges, collision boxes and collider tags (`sim::multibody` builds
//! it in rapier).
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

/// Mass of the fixed undercarriage (tracks and carbody frame), kg: it
/// moves nothing, so the physics leaves it out (its boxes carry no mass);
/// it weighs on the tracks all the same (`sim::track_load`).
pub const UNDERCARRIAGE_MASS: f64 = 6_700.0;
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
