//! Reach gates on a course (docs/SIMULATOR.md, "Reach gates"): which gates
//! are passed by moving the bucket out or in, where they are laid, and the
//! seed-free check that they stand clear of every other pole.
//!
//! A reach gate is the last gate of an arc of two or more, laid from the
//! swing gate before it, P: its circle lies `reach_distance` out (or in)
//! from P's radius, and its trailing pole stands on P's radial line, so
//! the bucket passes P, swings on by half a gap of arc and moves out (or
//! in) through the reach gate — a low path that changes reach and hardly
//! swings, as the real sessions' paths 2, 8 and 10 do.

use super::{CourseParams, Gate, GateKind, ARC_RADIUS_RANGE, POLE_BASE_HALF_WIDTH};
use crate::sim::config::{num, ConfigError, Domain};

/// Default [`CourseParams::reach_distance`], m: the least the default gap
/// allows ([`min_distance`] of 3 m is 2.35 m), rounded up.
pub const DEFAULT_DISTANCE: f64 = 2.4;
/// Largest [`CourseParams::reach_distance`], m.
const MAX_DISTANCE: f64 = 5.0;
/// Half-diagonal of a pole's square base plate, m: two plates whose poles
/// stand this twice apart cannot touch, however the line between them
/// lies.
const PLATE_REACH: f64 = POLE_BASE_HALF_WIDTH * std::f64::consts::SQRT_2;

/// Whether `d` is the default reach distance (a course JSON leaves it out).
pub(super) fn is_default_distance(d: &f64) -> bool {
    *d == DEFAULT_DISTANCE
}

/// Least reach distance for a gap of `gap` m: the reach gate's trailing
/// pole and the pole of the gate before it on the same radial line stand
/// two plates' half-diagonals apart.
pub fn min_distance(gap: f64) -> f64 {
    gap / 2.0 + 2.0 * PLATE_REACH
}

impl CourseParams {
    /// [`CourseParams::round_the_machine`] with the reach changes the real
    /// sessions' low paths make where its arcs allow them: gate 1 (the
    /// real path 2) out, gates 7 and 9 (paths 8 and 10) in — the real path
    /// 10 goes out, which from the outermost arc leaves the machine's
    /// band — and every arc 0.3 m further in, so the reach out from the
    /// first arc stays within 9 m. An option to measure, not the default
    /// (docs/SIMULATOR.md, "Reach gates").
    pub fn round_with_reach_gates() -> Self {
        Self {
            inner_radius: 6.2,
            reach_out: vec![1],
            reach_in: vec![7, 9],
            ..Self::round_the_machine()
        }
    }

    /// How gate `index` is passed.
    pub fn gate_kind(&self, index: usize) -> GateKind {
        if self.reach_out.contains(&index) {
            GateKind::ReachOut
        } else if self.reach_in.contains(&index) {
            GateKind::ReachIn
        } else {
            GateKind::Swing
        }
    }

    /// Swing gates of the arc whose `n` gates begin at gate `first` (its
    /// last may be a reach gate).
    pub(super) fn swing_gates(&self, first: usize, n: usize) -> usize {
        let reach_last = n > 0 && !self.gate_kind(first + n - 1).is_swing();
        n - usize::from(reach_last)
    }

    /// Angle a reach gate at the end of arc `arc` (its `n` gates beginning
    /// at gate `first`) takes of the sector, rad: the gap of arc between
    /// its poles at its circle's laid radius (0 without one). The arc's
    /// swing gates are spread over the rest, so the gates stay in the
    /// sector (validation, `check_room`, sees that the rest is room enough).
    pub(super) fn reach_span(&self, arc: usize, first: usize, n: usize) -> f64 {
        if n == 0 {
            return 0.0;
        }
        let kind = self.gate_kind(first + n - 1);
        if kind.is_swing() {
            return 0.0;
        }
        let radius = self.arc_radius(arc) + kind.radial_sign() * self.reach_distance;
        self.gap / radius
    }
}

/// Reach gate number `index` of kind `kind` on the arc running
/// `arc_direction` (world, +1 toward increasing angle), laid from the gate
/// before it, `prev`, with poles `pole_height` m tall.
pub(super) fn lay(
    params: &CourseParams,
    prev: &Gate,
    index: usize,
    kind: GateKind,
    arc_direction: f64,
    pole_height: f64,
) -> Gate {
    let radius = prev.radius + kind.radial_sign() * params.reach_distance;
    let half = params.gap / 2.0 / radius;
    let at = |angle: f64| {
        let (s, c) = angle.sin_cos();
        [radius * c, radius * s]
    };
    Gate {
        index,
        arc: prev.arc,
        angle: prev.angle + arc_direction * half,
        radius,
        pole_height,
        corridor_low: params.corridor_low,
        poles: [at(prev.angle), at(prev.angle + 2.0 * arc_direction * half)],
        kind,
    }
}

/// Where a pole's base plate may stand over every seed, in the
/// counter-clockwise layout as laid: polar angle and radius intervals.
#[derive(Debug, Clone, Copy)]
struct PoleBox {
    gate: usize,
    angle: [f64; 2],
    radius: [f64; 2],
}

impl PoleBox {
    /// The box widened by a plate's half-diagonal on every side.
    fn with_plate(self) -> Self {
        let near = (self.radius[0] - PLATE_REACH).max(0.1);
        let da = PLATE_REACH / near;
        Self {
            angle: [self.angle[0] - da, self.angle[1] + da],
            radius: [self.radius[0] - PLATE_REACH, self.radius[1] + PLATE_REACH],
            ..self
        }
    }

    fn overlaps(&self, other: &Self) -> bool {
        let tau = std::f64::consts::TAU;
        let radially = self.radius[0] <= other.radius[1] && other.radius[0] <= self.radius[1];
        radially
            && [-tau, 0.0, tau].iter().any(|turn| {
                self.angle[0] <= other.angle[1] + turn && other.angle[0] + turn <= self.angle[1]
            })
    }
}

fn refuse(field: &str, value: String, why: String) -> Result<(), ConfigError> {
    Err(ConfigError::invalid(field, value, why))
}

/// Check the reach gates (nothing to check without any): the lists name
/// distinct gates, each the last of an arc of two or more; the distance
/// lies in its domain; every seed's reach circles lie within
/// [`ARC_RADIUS_RANGE`]; and no reach gate's plates can touch another
/// gate's or reach into the finish zone.
pub(super) fn check(p: &CourseParams) -> Result<(), ConfigError> {
    if p.reach_out.is_empty() && p.reach_in.is_empty() {
        return Ok(());
    }
    let sizes = p.gates_per_arc();
    let mut seen = vec![false; p.gates];
    for (field, list) in [
        ("course.reach_out", &p.reach_out),
        ("course.reach_in", &p.reach_in),
    ] {
        for &g in list {
            let value = format!("{list:?}");
            if g >= p.gates {
                return refuse(
                    field,
                    value,
                    format!("names gate {g}; the gates are 0…{}", p.gates - 1),
                );
            }
            if std::mem::replace(&mut seen[g], true) {
                return refuse(
                    field,
                    value,
                    format!("names gate {g} twice (reach_out and reach_in together)"),
                );
            }
            let (first, n) = arc_span(&sizes, g);
            if g + 1 != first + n || n < 2 {
                return refuse(
                    field,
                    value,
                    format!(
                        "names gate {g}, which is not the last gate of an arc of two or more: a reach \
                         gate is laid from the swing gate before it on its arc"
                    ),
                );
            }
        }
    }
    Domain::closed(
        min_distance(p.gap),
        MAX_DISTANCE,
        "m (at least gap/2 + 0.849 m: two plates' half-diagonals)",
    )
    .check("course.reach_distance", p.reach_distance)?;
    check_room(p, &sizes)?;
    let boxes = pole_boxes(p, &sizes);
    let [r_lo, r_hi] = ARC_RADIUS_RANGE;
    for b in boxes.iter().filter(|b| !p.gate_kind(b.gate).is_swing()) {
        if b.radius[0] < r_lo || b.radius[1] > r_hi {
            return refuse(
                "course.reach_distance",
                num(p.reach_distance),
                format!(
                    "puts reach gate {}'s circle at {:.2}…{:.2} m over the seeds; it must lie within \
                     {r_lo}…{r_hi} m of the swing axis",
                    b.gate, b.radius[0], b.radius[1]
                ),
            );
        }
    }
    let finish = super::finish_zone(p).map(|f| PoleBox {
        gate: usize::MAX,
        angle: [
            p.sector_centre(p.arcs) - f.half_size / f.radius,
            p.sector_centre(p.arcs) + f.half_size / f.radius,
        ],
        radius: [f.radius - f.half_size, f.radius + f.half_size],
    });
    for reach in boxes.iter().filter(|b| !p.gate_kind(b.gate).is_swing()) {
        let plate = reach.with_plate();
        // The gate before it stands where the layout puts it, exactly:
        // `min_distance` keeps their plates apart.
        let clash = boxes
            .iter()
            .filter(|o| o.gate != reach.gate && o.gate + 1 != reach.gate)
            .find(|o| plate.overlaps(&o.with_plate()));
        if let Some(o) = clash {
            return refuse(
                "course.reach_distance",
                num(p.reach_distance),
                format!(
                    "lets reach gate {}'s poles stand on gate {}'s; move the reach gate \
                     (another gate, or a shorter reach_distance) or widen course.sweep",
                    reach.gate, o.gate
                ),
            );
        }
        if finish.is_some_and(|f| plate.overlaps(&f)) {
            return refuse(
                "course.reach_distance",
                num(p.reach_distance),
                format!(
                    "lets reach gate {}'s poles reach into the finish zone",
                    reach.gate
                ),
            );
        }
    }
    Ok(())
}

/// Each arc with a reach gate leaves its swing gates room in its sector:
/// the reach gate's angle (at its nearest circle over the seeds) less than
/// the sector, and two swing gates' inner plates apart by more than the
/// jitter can close. (Without it the swing gates would be laid backwards
/// or outside the sector, where the finish check does not look.)
fn check_room(p: &CourseParams, sizes: &[usize]) -> Result<(), ConfigError> {
    let [ja, jr] = p.jitter;
    let mut first = 0;
    for (arc, &n) in sizes.iter().enumerate() {
        let swings = p.swing_gates(first, n);
        let last = first + n;
        first = last;
        if swings == n {
            continue;
        }
        let kind = p.gate_kind(last - 1);
        let nearest = p.arc_radius(arc) - jr + kind.radial_sign() * p.reach_distance;
        let room = p.sector() - p.gap / nearest.max(0.1);
        let inner = (p.arc_radius(arc) - jr - p.gap / 2.0 - PLATE_REACH).max(0.1);
        let apart = 2.0 * PLATE_REACH / inner + 2.0 * ja;
        let crowded = swings > 1 && room / (swings - 1) as f64 <= apart;
        if room <= 0.0 || crowded {
            return refuse(
                "course.reach_distance",
                num(p.reach_distance),
                format!(
                    "leaves arc {arc}'s swing gates {} rad of its {} rad sector beside its reach \
                     gate; widen course.sweep or move the reach gate's circle outward",
                    num(room),
                    num(p.sector())
                ),
            );
        }
    }
    Ok(())
}

/// First gate and gate count of the arc holding gate `g`.
fn arc_span(sizes: &[usize], g: usize) -> (usize, usize) {
    let mut first = 0;
    for &n in sizes {
        if g < first + n {
            return (first, n);
        }
        first += n;
    }
    (first, 0)
}

/// Every pole's box over every seed, in the counter-clockwise layout as
/// laid (mirroring and whole turns keep distances).
fn pole_boxes(p: &CourseParams, sizes: &[usize]) -> Vec<PoleBox> {
    let [ja, jr] = p.jitter;
    let half_gap = p.gap / 2.0;
    let mut out = Vec::with_capacity(2 * p.gates);
    let mut first = 0;
    for (arc, &n) in sizes.iter().enumerate() {
        let swings = p.swing_gates(first, n);
        let span = p.reach_span(arc, first, n);
        let r_arc = p.arc_radius(arc);
        let dir = p.laid_direction(arc);
        let mut prev_angle = [0.0; 2];
        for k in 0..n {
            let gate = first + k;
            let kind = p.gate_kind(gate);
            if kind.is_swing() {
                let c = p.laid_swing_angle(arc, k, swings, span);
                prev_angle = [c - ja, c + ja];
                for side in [-1.0, 1.0] {
                    let r = r_arc + side * half_gap;
                    out.push(PoleBox {
                        gate,
                        angle: prev_angle,
                        radius: [r - jr, r + jr],
                    });
                }
            } else {
                let s = kind.radial_sign();
                let radius = [
                    r_arc - jr + s * p.reach_distance,
                    r_arc + jr + s * p.reach_distance,
                ];
                out.push(PoleBox {
                    gate,
                    angle: prev_angle,
                    radius,
                });
                // The leading pole: a gap of arc on, at the circle's radius.
                let turn = [p.gap / radius[1], p.gap / radius[0]].map(|t| dir * t);
                let ends = [
                    prev_angle[0] + turn[0],
                    prev_angle[1] + turn[0],
                    prev_angle[0] + turn[1],
                    prev_angle[1] + turn[1],
                ];
                let lo = ends.iter().copied().fold(f64::INFINITY, f64::min);
                let hi = ends.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                out.push(PoleBox {
                    gate,
                    angle: [lo, hi],
                    radius,
                });
            }
        }
        first += n;
    }
    out
}

#[cfg(test)]
#[path = "course_reach_tests.rs"]
mod tests;
