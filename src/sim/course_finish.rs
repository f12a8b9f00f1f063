//! The finish of a course with [`CourseParams::return_to_start`]
//! (docs/SIMULATOR.md, "The final path"): where the bucket is set down
//! after the last gate, and the seed-free check that no pole can stand in
//! its zone.

use serde::{Deserialize, Serialize};

use super::{
    wrap_angle, CourseParams, ARC_RADIUS_RANGE, POLE_BASE_HALF_WIDTH, SET_DOWN_AIM, SET_DOWN_HEIGHT,
};
use crate::sim::config::{num, ConfigError};

/// Where a course with [`CourseParams::return_to_start`] ends: the teeth
/// set down (at most [`SET_DOWN_HEIGHT`]) within `half_size` of this point
/// along the arc and across it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Finish {
    /// Polar angle of the zone's centre, rad (world).
    pub angle: f64,
    /// Its distance from the swing axis, m.
    pub radius: f64,
    /// Half the zone's side, m (half a gate's gap).
    pub half_size: f64,
}

impl Finish {
    /// Where the bucket is set down, world, m: the zone's centre at
    /// [`SET_DOWN_AIM`].
    pub fn aim(&self) -> [f64; 3] {
        let (s, c) = self.angle.sin_cos();
        [self.radius * c, self.radius * s, SET_DOWN_AIM]
    }

    /// Whether the teeth at polar angle `phi` (rad), radius `r` and
    /// height `z` (m) are set down in the zone.
    pub fn set_down(&self, phi: f64, r: f64, z: f64) -> bool {
        let along = wrap_angle(phi - self.angle) * self.radius;
        z <= SET_DOWN_HEIGHT
            && along.abs() <= self.half_size
            && (r - self.radius).abs() <= self.half_size
    }
}

/// [`Course::finish`] of a layout drawn from `params`.
pub(super) fn finish_zone(params: &CourseParams) -> Option<Finish> {
    if !params.return_to_start {
        return None;
    }
    Some(Finish {
        angle: params.mirror(params.sector_centre(params.arcs)),
        radius: params.arc_radius(params.arcs),
        half_size: params.gap / 2.0,
    })
}

impl CourseParams {
    /// With `return_to_start`: the finish lies within the arcs' band of
    /// radii, and no pole of any seed's layout can reach into its zone, its
    /// base plate included (a set-down there would touch it). Seed-free, so
    /// that a configuration that validates builds on every seed: each
    /// arc's poles are bounded by its sector and radius widened by the
    /// jitter. The bucket's own width is not counted: the zone is where the
    /// teeth are set down.
    pub(super) fn check_finish_clear(&self) -> Result<(), ConfigError> {
        let Some(f) = finish_zone(self) else {
            return Ok(());
        };
        let refuse = |why: String| Err(ConfigError::invalid("course.return_to_start", true, why));
        let [r_lo, r_hi] = ARC_RADIUS_RANGE;
        if !(r_lo..=r_hi).contains(&f.radius) {
            return refuse(format!(
                "puts the finish at {} m (where one more arc would lie); it must lie within \
                 {r_lo}…{r_hi} m of the swing axis: shorten course.arc_spacing or course.inner_radius, or give course.arc_radii",
                num(f.radius)
            ));
        }
        // A plate's corner reaches its half-diagonal from the pole.
        let plate = POLE_BASE_HALF_WIDTH * std::f64::consts::SQRT_2;
        let zone_angle = f.half_size / f.radius;
        for arc in 0..self.arcs {
            let centre = self.mirror(self.sector_centre(arc));
            let half = self.sector() / 2.0 + self.jitter[0];
            let radius = self.arc_radius(arc);
            let reaches = [-1.0, 1.0].iter().any(|side| {
                let (near, far) = (
                    radius + side * self.gap / 2.0 - self.jitter[1],
                    radius + side * self.gap / 2.0 + self.jitter[1],
                );
                let radially =
                    far + plate >= f.radius - f.half_size && near - plate <= f.radius + f.half_size;
                let across = plate / (near - plate).max(0.1);
                radially && wrap_angle(centre - f.angle).abs() <= half + zone_angle + across
            });
            if reaches {
                return refuse(format!(
                    "arc {arc}'s poles may reach into the finish zone (the middle of the sector after \
                     the last arc); widen course.sweep or course.sector_gap, or narrow course.gap"
                ));
            }
        }
        Ok(())
    }
}
