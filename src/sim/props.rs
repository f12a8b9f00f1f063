//! The course's props in rapier: the ground, the poles on their weighted
//! bases and the balls seated on them.

use rapier3d::prelude::*;

use crate::sim::convert::vec_to;
use crate::sim::course::{Course, POLE_BASE_HALF_WIDTH, POLE_BASE_MASS, SEAT_RADIUS};
use crate::sim::machine::tag;
use crate::sim::multibody::groups;

/// Rapier handles of the course props.
#[derive(Debug, Clone)]
pub struct CourseHandles {
    /// Pole bodies, two per gate.
    pub poles: Vec<RigidBodyHandle>,
    /// Pole colliders (one compound each: post, base plate, seat).
    pub pole_colliders: Vec<ColliderHandle>,
    /// Ball bodies, one per pole.
    pub balls: Vec<RigidBodyHandle>,
    /// The ground collider.
    pub ground: ColliderHandle,
}

/// Build the ground, poles and balls. Poles and balls start asleep, exactly
/// at rest, so untouched props cost nothing per step; any contact with an
/// awake body wakes them.
pub fn build(world: &mut PhysicsWorld, course: &Course) -> CourseHandles {
    let ground_body = world.insert_body(RigidBodyBuilder::fixed());
    let ground = world.insert_collider(
        ColliderBuilder::cuboid(60.0, 60.0, 0.5)
            .translation(Vector::new(0.0, 0.0, -0.5))
            .friction(0.8)
            .collision_groups(groups::of(groups::GROUND))
            .user_data(tag::GROUND),
        Some(ground_body),
    );
    let p = &course.params;
    let mut poles = Vec::new();
    let mut pole_colliders = Vec::new();
    let mut balls = Vec::new();
    for i in 0..course.pole_count() {
        let (base, h) = course.pole(i);
        let pole = world.insert_body(
            RigidBodyBuilder::dynamic()
                .translation(vec_to(&[base[0], base[1], h / 2.0].into()))
                .sleeping(true),
        );
        // One compound collider per pole: a square post on a weighted base
        // plate (Arc Swipe poles stand in weighted bases), with a seat of four
        // short strips on top, inside the ball's radius, so the ball rests on
        // their inner edges and overhangs the post on every side (a bucket
        // sweeping past meets the ball first). One collider, not six, keeps
        // the broad phase small.
        let r = p.pole_radius as f32;
        let hh = (h / 2.0) as f32;
        let seat = SEAT_RADIUS as f32;
        let at = |x: f32, y: f32, z: f32| Pose::from_translation(Vector::new(x, y, z));
        let mut parts = vec![
            (at(0.0, 0.0, 0.0), SharedShape::cuboid(r, r, hh)),
            (
                at(0.0, 0.0, 0.04 - hh),
                SharedShape::cuboid(
                    POLE_BASE_HALF_WIDTH as f32,
                    POLE_BASE_HALF_WIDTH as f32,
                    0.04,
                ),
            ),
        ];
        for (dx, dy, ex, ey) in [
            (seat, 0.0, 0.005, 0.02),
            (-seat, 0.0, 0.005, 0.02),
            (0.0, seat, 0.02, 0.005),
            (0.0, -seat, 0.02, 0.005),
        ] {
            parts.push((at(dx, dy, hh + 0.003), SharedShape::cuboid(ex, ey, 0.003)));
        }
        let c = world.insert_collider(
            ColliderBuilder::new(SharedShape::compound(parts))
                .mass((p.pole_mass + POLE_BASE_MASS) as f32)
                .friction(0.7)
                .collision_groups(groups::of(groups::PROPS))
                .user_data(tag::POLE | i as u128),
            Some(pole),
        );
        let ball = world.insert_body(
            RigidBodyBuilder::dynamic()
                .translation(vec_to(
                    &[base[0], base[1], h + p.ball_radius + 0.0005].into(),
                ))
                .sleeping(true)
                .angular_damping(1.0),
        );
        world.insert_collider(
            ColliderBuilder::ball(p.ball_radius as f32)
                .mass(p.ball_mass as f32)
                .friction(0.7)
                .restitution(0.6)
                .collision_groups(groups::of(groups::PROPS))
                .user_data(tag::BALL | i as u128),
            Some(ball),
        );
        poles.push(pole);
        pole_colliders.push(c);
        balls.push(ball);
    }
    CourseHandles {
        poles,
        pole_colliders,
        balls,
        ground,
    }
}
