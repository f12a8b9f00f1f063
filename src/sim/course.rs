//! The Arc Swipe course: gates of two upright poles with a tennis ball on
//! top, on arcs around the machine.
//!
//! Layout (world frame, z up, machine at the origin facing +x): gates are
//! split over `arcs` arcs (`arc_sizes` gates each, or evenly), the first at
//! `inner_radius`, each next one `arc_spacing` further out (or each at its
//! own radius, `arc_radii`). The arcs share
//! the `sweep` centred on polar angle `heading` in disjoint sectors
//! (`sector_gap` between them), so no arc's path runs through another arc's
//! poles; to go from one arc to the next the operator lifts the bucket over
//! the poles.
//!
//! The default is the real exercise's structure as its sessions show it
//! (`docs/SIMULATOR.md`, "The Arc Swipe course"): eleven goals — the start, where the
//! bucket rests at t = 0 and which Vortex counts as goal 1, then ten gates —
//! so ten short paths, one from each goal to the next. Arcs of 2, 1, 2, 1,
//! 2 and 2 gates: the paths that stay on an arc are low sweeps (the real
//! sessions' paths 1, 2, 5, 8 and 10, bucket under 1 m or at the gate's
//! height), the ones that change arc lift over the poles (paths 3, 4, 6, 7
//! and 9, bucket up to 2.5–4 m). The first arc starts just counter-clockwise
//! of the machine's front, where the bucket starts, so the first path is a
//! low one, as in the data. A gate sits at polar angle `φ`
//! on its arc; its
//! two poles stand on the radial line at `r ± gap/2`, so the bucket passes
//! between them by swinging along the arc. Arcs alternate direction: the
//! first runs toward increasing `φ` (counter-clockwise seen from above), the
//! next back. A gate is passed when the bucket teeth cross its radial plane
//! in the arc's direction between the poles, no higher than the pole top
//! (`sim::exercise`). `corridor_low` is no rule: it is the bottom of the
//! band an operator aims through (the scripted operators and the PPO
//! goal sweep at its middle); a real bucket passes down to the ground.
//! Those are swing gates; with `reach_out` / `reach_in` (none by default)
//! an arc's last gate is a reach gate instead, passed by moving the bucket
//! out or in (`sim::gate`, `course_reach.rs`). With `return_to_start` the
//! course ends at a finish (`course_finish.rs`).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::sim::config::{check_count, num, ConfigError, Domain};
pub use crate::sim::gate::{Gate, GateKind};
pub use reach::min_distance as min_reach_distance;

#[path = "course_finish.rs"]
mod finish;
#[path = "course_reach.rs"]
mod reach;

use finish::finish_zone;
pub use finish::Finish;

/// Mass of a pole's base plate, kg.
pub const POLE_BASE_MASS: f64 = 12.0;
/// Half the side of a pole's square base plate, m (part of the pole's
/// collider: a touch of it is a pole touch).
pub const POLE_BASE_HALF_WIDTH: f64 = 0.3;
/// Distance of the ball seat's strips from the pole axis, m.
pub const SEAT_RADIUS: f64 = 0.022;

/// Height of a seated ball's centre above its pole top, m: the ball rests on
/// the inner edges (`SEAT_RADIUS − 5 mm`) of 6 mm tall strips.
pub fn ball_rest_height(ball_radius: f64) -> f64 {
    let edge = SEAT_RADIUS - 0.005;
    0.006 + (ball_radius * ball_radius - edge * edge).max(0.0).sqrt() + 0.0005
}

/// Parameters of a course layout. In a configuration file any field may be
/// omitted (it keeps its default) and an unknown field is an error.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CourseParams {
    /// Number of gates (the course's goals are these and the start).
    pub gates: usize,
    /// Number of arcs the gates are split over.
    pub arcs: usize,
    /// Gates on each arc, in order (`arcs` entries summing to `gates`); empty
    /// splits the gates evenly, the last arc taking what is left.
    pub arc_sizes: Vec<usize>,
    /// Polar angle of the sweep's centre, rad (0 = straight ahead, +x).
    pub heading: f64,
    /// Radius of the first arc, m.
    pub inner_radius: f64,
    /// Radial distance between arcs, m.
    pub arc_spacing: f64,
    /// Radius of each arc, m: `arcs` entries, or `arcs + 1` with the
    /// finish's last (where one more arc would lie; without it, one
    /// `arc_spacing` past the last arc). Empty (the default): the first
    /// arc at `inner_radius`, each next one `arc_spacing` further out.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub arc_radii: Vec<f64>,
    /// Total angle the arcs' sectors share, centred on `heading`, rad.
    pub sweep: f64,
    /// Angle between neighbouring arcs' sectors, rad.
    pub sector_gap: f64,
    /// Distance between the two poles of a gate, m.
    pub gap: f64,
    /// Pole height range `[min, max]`, m.
    pub pole_height: [f64; 2],
    /// Bottom of the height band an operator aims through a gate, m (the
    /// band's middle is where the scripted operators and the PPO goal
    /// sweep); not a rule of the exercise, which has no floor above the
    /// ground.
    pub corridor_low: f64,
    /// Random jitter of each gate's angle (rad) and radius (m).
    pub jitter: [f64; 2],
    /// Pole half-width (square post), m.
    pub pole_radius: f64,
    /// Pole mass, kg.
    pub pole_mass: f64,
    /// Tennis ball radius, m.
    pub ball_radius: f64,
    /// Tennis ball mass, kg.
    pub ball_mass: f64,
    /// The final path (off by default; the next regeneration's rule,
    /// docs/SIMULATOR.md "The final path"): after the last gate the
    /// session runs on until the operator has set the bucket down at the
    /// finish ([`Course::finish`]), as every completed real session does
    /// after a lift over the poles (the rule asks for the set-down only).
    /// Off, the session ends on the last gate.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub return_to_start: bool,
    /// The course runs clockwise seen from above (toward decreasing polar
    /// angle), as the real exercise does ("The real course's bearings" in
    /// docs/SIMULATOR.md): the layout is the counter-clockwise one mirrored
    /// about `heading`. Off (the default), counter-clockwise.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub clockwise: bool,
    /// Every arc runs in the course's direction, so the course goes once
    /// round its sweep; off (the default), arcs alternate direction (the
    /// second runs back, and so on).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub one_way: bool,
    /// Gates passed by moving the bucket out rather than by swinging
    /// (indices; [`GateKind::ReachOut`], `course_reach.rs`): each must be the
    /// last gate of an arc of two or more, and is laid from the gate before
    /// it. Empty (the default), every gate is a swing gate.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub reach_out: Vec<usize>,
    /// Gates passed by moving the bucket in ([`GateKind::ReachIn`]), as
    /// `reach_out`.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub reach_in: Vec<usize>,
    /// Radial distance from the gate before a reach gate to the reach
    /// gate's circle, m (out or in); at least `gap/2` plus two base plates'
    /// half-diagonals, so the reach gate's trailing pole stands clear of
    /// the pole of the gate before it on the same radial line.
    #[serde(skip_serializing_if = "reach::is_default_distance")]
    pub reach_distance: f64,
}

impl Default for CourseParams {
    /// Today's course: [`CourseParams::front_sweep`] (docs/SIMULATOR.md,
    /// "The Arc Swipe course"; the next regeneration makes it
    /// [`CourseParams::round_the_machine`]'s, "Decided in session 39").
    fn default() -> Self {
        Self::front_sweep()
    }
}

impl CourseParams {
    /// The course of sessions 14 to 39: ten gates on six arcs of 2, 1, 2,
    /// 1, 2 and 2 gates in a 2.6 rad (149°) sweep in front of the machine,
    /// laid counter-clockwise from the first gate at 0.25 rad, the arcs
    /// alternating direction from 6.5 m out in 0.3 m steps, ending on the
    /// last gate (docs/SIMULATOR.md, "The Arc Swipe course"). The layout
    /// every other preset starts from.
    pub fn front_sweep() -> Self {
        Self {
            gates: 10,
            arcs: 6,
            arc_sizes: DEFAULT_ARC_SIZES.to_vec(),
            // The first gate at 0.25 rad: its approach (0.18 rad before it)
            // is where the bucket rests at the default start (swing 0).
            heading: 0.25 + 2.6 / 2.0,
            inner_radius: 6.5,
            arc_spacing: 0.3,
            arc_radii: Vec::new(),
            sweep: 2.6,
            sector_gap: 0.15,
            gap: 3.0,
            pole_height: [1.6, 2.2],
            corridor_low: 0.3,
            jitter: [0.05, 0.2],
            pole_radius: 0.025,
            pole_mass: 4.0,
            ball_radius: 0.034,
            ball_mass: 0.058,
            return_to_start: false,
            clockwise: false,
            one_way: false,
            reach_out: Vec::new(),
            reach_in: Vec::new(),
            reach_distance: reach::DEFAULT_DISTANCE,
        }
    }
}

/// The default course's gates per arc: the real exercise's low paths stay on
/// an arc, its lifts change arc (module doc).
pub const DEFAULT_ARC_SIZES: [usize; 6] = [2, 1, 2, 1, 2, 2];

/// Goals a session has met at its start: Vortex counts the start as goal 1
/// (`Exercise Number of goals met` is 1 at t = 0).
pub const START_GOALS: usize = 1;

/// Most gates a course may have (a pole bit mask holds 128 poles).
pub const MAX_GATES: usize = 64;
/// Distance band from the swing axis every arc must lie in, m.
pub const ARC_RADIUS_RANGE: [f64; 2] = [4.0, 9.0];
/// Smallest angular sector each arc must get, rad.
pub const MIN_SECTOR: f64 = 0.1;
/// Teeth height at or below which the bucket is set down, m (the real
/// sessions end with the teeth at 0.20–0.34 m, 6 of 6 completed ones).
pub const SET_DOWN_HEIGHT: f64 = 0.35;
/// Teeth height an operator or a policy aims at to set the bucket down at
/// the finish, m: half the set-down height, so it is met with room to spare.
pub const SET_DOWN_AIM: f64 = SET_DOWN_HEIGHT / 2.0;

/// `a` wrapped into [−π, π), rad.
pub fn wrap_angle(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let mut x = (a + std::f64::consts::PI) % t;
    if x < 0.0 {
        x += t;
    }
    x - std::f64::consts::PI
}

/// Tallest pole, m.
pub const MAX_POLE_HEIGHT: f64 = 5.0;
/// Least height of a pole above the corridor's floor, m.
pub const POLE_ABOVE_CORRIDOR: f64 = 0.8;

impl CourseParams {
    /// The course round the machine that the real sessions' track pressures
    /// show (docs/SIMULATOR.md, "Read in session 37: the real course's
    /// bearings"): the default's arcs and gates, laid clockwise in seven
    /// equal sectors right round the machine, each arc running the course's
    /// way (`one_way`), and the final path on (`return_to_start`), to the
    /// seventh sector, whose middle is straight ahead, where the bucket
    /// starts. Not the default until the next regeneration.
    pub fn round_the_machine() -> Self {
        let d = Self::front_sweep();
        let turn_share = std::f64::consts::TAU / (d.arcs as f64 + 1.0);
        Self {
            // Six sectors and the five gaps between them; the finish's
            // sector and the two gaps beside it close the turn.
            sweep: d.arcs as f64 * turn_share - d.sector_gap,
            // Mirrored about the back, the finish's sector centres on 0.
            heading: std::f64::consts::PI,
            clockwise: true,
            one_way: true,
            return_to_start: true,
            ..d
        }
    }

    /// Radius of arc `arc`, m, as laid (before jitter); for `arc ==
    /// arcs`, where one more arc would lie: the finish's.
    pub fn arc_radius(&self, arc: usize) -> f64 {
        match (self.arc_radii.get(arc), self.arc_radii.last()) {
            (Some(&r), _) => r,
            (None, Some(&last)) => last + self.arc_spacing,
            (None, None) => self.inner_radius + arc as f64 * self.arc_spacing,
        }
    }

    /// Angle of each arc's sector, rad.
    fn sector(&self) -> f64 {
        (self.sweep - self.sector_gap * (self.arcs as f64 - 1.0)) / self.arcs as f64
    }

    /// Low end of arc `arc`'s sector, rad (for `arc == arcs`, where one
    /// more arc's would begin: the finish's sector).
    fn sector_start(&self, arc: usize) -> f64 {
        self.heading - self.sweep / 2.0 + arc as f64 * (self.sector() + self.sector_gap)
    }

    /// Middle of arc `arc`'s sector, rad (for `arc == arcs`, the finish's),
    /// as laid.
    fn sector_centre(&self, arc: usize) -> f64 {
        self.sector_start(arc) + self.sector() / 2.0
    }

    /// Laid angle (rad, the counter-clockwise layout, before jitter) of the
    /// `k`-th of the `swings` swing gates of arc `arc`: spread evenly from
    /// end to end of its sector less the angle `span` a reach gate at its
    /// end takes (one alone in the middle of that room, so it and the reach
    /// gate together are centred), from the end the arc starts at
    /// (odd arcs of an alternating course run back, so their first gate is
    /// at the sector's high end).
    fn laid_swing_angle(&self, arc: usize, k: usize, swings: usize, span: f64) -> f64 {
        let frac = if swings == 1 {
            0.5
        } else {
            k as f64 / (swings - 1) as f64
        };
        let room = self.sector() - span;
        if self.laid_direction(arc) > 0.0 {
            self.sector_start(arc) + frac * room
        } else {
            self.sector_start(arc) + span + (1.0 - frac) * room
        }
    }

    /// A polar angle of the counter-clockwise layout as laid (rad): itself,
    /// or mirrored about `heading` on a clockwise course.
    fn mirror(&self, angle: f64) -> f64 {
        if self.clockwise {
            2.0 * self.heading - angle
        } else {
            angle
        }
    }

    /// Direction of travel of arc `arc` in the counter-clockwise layout as
    /// laid (+1 toward increasing angle): alternating unless `one_way`.
    fn laid_direction(&self, arc: usize) -> f64 {
        if self.one_way || arc % 2 == 0 {
            1.0
        } else {
            -1.0
        }
    }

    /// Gates on each arc: `arc_sizes`, or an even split when it is empty.
    pub fn gates_per_arc(&self) -> Vec<usize> {
        if !self.arc_sizes.is_empty() {
            return self.arc_sizes.clone();
        }
        let per_arc = self.gates.div_ceil(self.arcs.max(1));
        (0..self.arcs)
            .map(|a| self.gates.saturating_sub(a * per_arc).min(per_arc))
            .collect()
    }

    /// Check every field against its domain (`docs/SIMULATOR.md`,
    /// Configuration); fields are named `course.<field>`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_count("course.gates", self.gates, 1, MAX_GATES)?;
        check_count("course.arcs", self.arcs, 1, self.gates)?;
        if !self.arc_sizes.is_empty() {
            // Checked: a count near usize::MAX must not wrap to `gates`.
            let sum = self
                .arc_sizes
                .iter()
                .try_fold(0_usize, |acc, &n| acc.checked_add(n));
            if self.arc_sizes.len() != self.arcs
                || sum != Some(self.gates)
                || self.arc_sizes.iter().any(|&n| n == 0 || n > self.gates)
            {
                return Err(ConfigError::invalid(
                    "course.arc_sizes",
                    format!("{:?}", self.arc_sizes),
                    format!(
                        "must list `arcs` ({}) counts of at least 1 summing to `gates` ({}); \
                         [] splits the gates evenly",
                        self.arcs, self.gates
                    ),
                ));
            }
        } else if self.gates_per_arc().contains(&0) {
            return Err(ConfigError::invalid(
                "course.arcs",
                self.arcs.to_string(),
                format!(
                    "leaves an arc without a gate when {} gates are split evenly; \
                     give course.arc_sizes",
                    self.gates
                ),
            ));
        }
        Domain::closed(-std::f64::consts::TAU, std::f64::consts::TAU, "rad")
            .check("course.heading", self.heading)?;
        let [r_lo, r_hi] = ARC_RADIUS_RANGE;
        Domain::closed(r_lo, r_hi, "m").check("course.inner_radius", self.inner_radius)?;
        Domain::closed(r_lo - r_hi, r_hi - r_lo, "m")
            .check("course.arc_spacing", self.arc_spacing)?;
        if !self.arc_radii.is_empty() {
            if ![self.arcs, self.arcs + 1].contains(&self.arc_radii.len()) {
                return Err(ConfigError::invalid(
                    "course.arc_radii",
                    format!("{:?}", self.arc_radii),
                    format!(
                        "must list `arcs` ({0}) radii, or {1} with the finish's last; [] spaces \
                         the arcs by course.arc_spacing",
                        self.arcs,
                        self.arcs + 1
                    ),
                ));
            }
            Domain::closed(r_lo, r_hi, "m (every arc within reach)")
                .check_each("course.arc_radii", &self.arc_radii)?;
        }
        let last = self.arc_radius(self.arcs - 1);
        if !(r_lo..=r_hi).contains(&last) {
            return Err(ConfigError::invalid(
                "course.arc_spacing",
                num(self.arc_spacing),
                format!(
                    "puts the last arc at {} m; every arc must lie within \
                     {r_lo}…{r_hi} m of the swing axis",
                    num(last)
                ),
            ));
        }
        let tau = std::f64::consts::TAU;
        Domain::above(0.0, tau, "rad").check("course.sweep", self.sweep)?;
        Domain::closed(0.0, 4.0, "rad").check("course.sector_gap", self.sector_gap)?;
        if self.sector() <= MIN_SECTOR {
            return Err(ConfigError::invalid(
                "course.sweep",
                num(self.sweep),
                format!(
                    "leaves {} rad per arc; (sweep − sector_gap · (arcs − 1)) / arcs \
                     must exceed {MIN_SECTOR} rad",
                    num(self.sector())
                ),
            ));
        }
        // Around the machine, the last arc's sector must end a gap before
        // the first one's begins (a finish, where one more arc would lie,
        // is judged by `check_finish_clear`: no pole may reach its zone).
        if self.sweep + self.sector_gap > tau + 1e-9 {
            return Err(ConfigError::invalid(
                "course.sweep",
                num(self.sweep),
                "overlaps itself around the machine: sweep + sector_gap must not exceed 2π rad",
            ));
        }
        Domain::closed(1.8, 5.0, "m (a 1.2 m bucket passes between)")
            .check("course.gap", self.gap)?;
        Domain::closed(0.0, MAX_POLE_HEIGHT - POLE_ABOVE_CORRIDOR, "m")
            .check("course.corridor_low", self.corridor_low)?;
        let [h_min, h_max] = self.pole_height;
        Domain::closed(
            self.corridor_low + POLE_ABOVE_CORRIDOR,
            MAX_POLE_HEIGHT,
            "m (at least corridor_low + 0.8 m)",
        )
        .check("course.pole_height[0]", h_min)?;
        Domain::closed(h_min, MAX_POLE_HEIGHT, "m (at least pole_height[0])")
            .check("course.pole_height[1]", h_max)?;
        Domain::closed(0.0, 0.5, "rad").check("course.jitter[0]", self.jitter[0])?;
        Domain::closed(0.0, 1.0, "m").check("course.jitter[1]", self.jitter[1])?;
        Domain::closed(0.005, 0.2, "m").check("course.pole_radius", self.pole_radius)?;
        Domain::closed(0.1, 1000.0, "kg").check("course.pole_mass", self.pole_mass)?;
        Domain::closed(0.005, 0.5, "m").check("course.ball_radius", self.ball_radius)?;
        Domain::closed(0.001, 100.0, "kg").check("course.ball_mass", self.ball_mass)?;
        self.check_finish_clear()?;
        reach::check(self)
    }
}

/// A serialisable course description (what the HUD draws).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Course {
    /// The seed the layout was drawn from.
    pub seed: u64,
    /// The parameters used.
    pub params: CourseParams,
    /// Gates in passing order.
    pub gates: Vec<Gate>,
    /// Direction of travel of each arc: +1 toward increasing angle, −1 back.
    pub arc_direction: Vec<f64>,
    /// The finish zone of a course with [`CourseParams::return_to_start`]
    /// ([`Course::finish`]); left out of the JSON without one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub finish: Option<Finish>,
}

/// The whole turns (rad, a multiple of 2π) that bring `angle` within half
/// a turn of `reference`.
fn turns_to(angle: f64, reference: f64) -> f64 {
    ((reference - angle) / std::f64::consts::TAU).round() * std::f64::consts::TAU
}

impl Course {
    /// Draw a layout from `params` with `seed`.
    pub fn generate(params: &CourseParams, seed: u64) -> Result<Self, ConfigError> {
        params.validate()?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut gates = Vec::with_capacity(params.gates);
        let mut arc_direction = Vec::with_capacity(params.arcs);
        // The laid angles run on without a jump, so one whole-turn offset
        // for all: the one that brings the first gate within half a turn of
        // swing 0, where the bucket starts by default (a course round the
        // machine then counts its angles on round from there).
        let mut offset = None;
        for (arc, n) in params.gates_per_arc().into_iter().enumerate() {
            let dir = params.laid_direction(arc);
            let world_direction = if params.clockwise { -dir } else { dir };
            arc_direction.push(world_direction);
            let swings = params.swing_gates(gates.len(), n);
            let span = params.reach_span(arc, gates.len(), n);
            for k in 0..n {
                // Every gate draws its three numbers, a reach gate too (it
                // uses its height only), so the gates after it are drawn
                // as they would be without it.
                let jitter_angle = rng.random_range(-params.jitter[0]..=params.jitter[0]);
                let jitter_radius = rng.random_range(-params.jitter[1]..=params.jitter[1]);
                let h = rng.random_range(params.pole_height[0]..=params.pole_height[1]);
                let index = gates.len();
                let kind = params.gate_kind(index);
                if let (false, Some(prev)) = (kind.is_swing(), gates.last()) {
                    // Validation has made it the last of its arc, after a
                    // swing gate of the same arc.
                    let gate = reach::lay(params, prev, index, kind, world_direction, h);
                    gates.push(gate);
                    continue;
                }
                let laid = params.laid_swing_angle(arc, k, swings, span) + jitter_angle;
                let mirrored = params.mirror(laid);
                let angle = mirrored + *offset.get_or_insert(turns_to(mirrored, 0.0));
                let radius = params.arc_radius(arc) + jitter_radius;
                let (s, c) = angle.sin_cos();
                let r_in = radius - params.gap / 2.0;
                let r_out = radius + params.gap / 2.0;
                gates.push(Gate {
                    index,
                    arc,
                    angle,
                    radius,
                    pole_height: h,
                    corridor_low: params.corridor_low,
                    poles: [[r_in * c, r_in * s], [r_out * c, r_out * s]],
                    kind,
                });
            }
        }
        let finish = finish_zone(params)
            .filter(|_| !gates.is_empty())
            .map(|f| Finish {
                angle: f.angle + offset.unwrap_or(0.0),
                ..f
            });
        let course = Self {
            seed,
            params: params.clone(),
            gates,
            arc_direction,
            finish,
        };
        Ok(course)
    }

    /// Height of the tallest pole top, m (0 for a course without gates).
    pub fn tallest_pole(&self) -> f64 {
        self.gates.iter().map(|g| g.pole_height).fold(0.0, f64::max)
    }

    /// Goals of the course as Vortex counts them (`Exercise Number of goals
    /// met` at completion): the start, then every gate.
    pub fn goal_count(&self) -> usize {
        self.gates.len() + START_GOALS
    }

    /// Number of poles (two per gate).
    pub fn pole_count(&self) -> usize {
        self.gates.len() * 2
    }

    /// Base (x, y) and height of pole `i` (gate `i / 2`, inner when even).
    pub fn pole(&self, i: usize) -> ([f64; 2], f64) {
        let g = &self.gates[i / 2];
        (g.poles[i % 2], g.pole_height)
    }

    /// The finish zone of a course with [`CourseParams::return_to_start`]
    /// (`None` without it, or without gates): where one more arc would lie
    /// by the layout's rule — the middle of the next sector, at the next
    /// arc's radius — so the final path is as long as one more of the
    /// course's lifts over the poles (the real sessions' final paths last
    /// as long as their lifts: 0.7–1.2 × their mean, 23–28 s for the
    /// experts), and the set-down is clear of the last arc's poles
    /// (checked by validation).
    pub fn finish(&self) -> Option<Finish> {
        self.finish
    }

    /// Gates of arc `arc`, as an index range.
    pub fn arc_gates(&self, arc: usize) -> std::ops::Range<usize> {
        let first = self.gates.iter().position(|g| g.arc == arc).unwrap_or(0);
        let n = self.gates.iter().filter(|g| g.arc == arc).count();
        first..first + n
    }
}

#[cfg(test)]
#[path = "course_tests.rs"]
mod tests;
