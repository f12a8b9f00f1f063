//! Scripted reference operators. They drive through the same [`Setpoints`]
//! a trainee uses and see only what a trainee sees: the machine's joint
//! state, the bucket teeth and the course (with the next gate, as the HUD
//! shows it).
//!
//! Both share one plan: for each arc, lift the bucket over the poles to the
//! arc's approach point, lower it into the corridor, sweep through the gates
//! along the arc, and lift out after the last one. A carrot moves along that
//! path at the operator's preferred speed; inverse kinematics turns the
//! carrot into joint targets.
//! - `smooth` (an expert): proportional control with feed-forward, all
//!   functions moved together, commands limited and low-pass filtered;
//! - `aggressive` (the paper's task-reward-only policy): bang-bang control,
//!   full stroke or nothing, a fast carrot.

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use crate::kinematics::solve_arm;
use crate::sim::machine::JOINT_LIMITS;
use crate::sim::{Course, JointState, Setpoints, Sim};

/// What the operator sees each step.
#[derive(Debug, Clone, Copy)]
pub struct Observation<'a> {
    /// The course.
    pub course: &'a Course,
    /// Simulated time, s.
    pub time: f64,
    /// Joint states.
    pub joints: &'a [JointState; 4],
    /// Bucket teeth, world, m.
    pub tip: [f64; 3],
    /// Next gate to pass.
    pub next_gate: usize,
}

impl<'a> Observation<'a> {
    /// What a trainee of `sim` sees now.
    pub fn of(sim: &'a Sim) -> Self {
        let out = sim.output();
        Self {
            course: sim.course(),
            time: out.time,
            joints: &out.joints,
            tip: out.tip,
            next_gate: sim.next_gate(),
        }
    }
}

/// Named operator styles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Style {
    /// Coordinated and careful.
    Smooth,
    /// Bang-bang.
    Aggressive,
}

impl Style {
    /// The name used on the command line and in output.
    pub fn name(self) -> &'static str {
        match self {
            Style::Smooth => "smooth",
            Style::Aggressive => "aggressive",
        }
    }
}

/// A point on the plan in cylindrical coordinates: polar angle (rad),
/// radius (m), teeth height (m).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Waypoint {
    phi: f64,
    r: f64,
    z: f64,
}

/// A scripted operator.
#[derive(Debug, Clone)]
pub struct ScriptedOperator {
    style: Style,
    plan: Vec<Waypoint>,
    segment: usize,
    carrot: Option<Waypoint>,
    last_target: Option<[f64; 4]>,
    filtered: [f64; 4],
}

/// Teeth angle held through the course: pointing nearly straight down, so
/// the bucket is narrow radially between the poles.
const BUCKET_ANGLE: f64 = -1.45;
/// Height over every pole for moving between arcs, m.
const SAFE_CLEARANCE: f64 = 1.0;
/// Angle before the first and after the last gate of an arc, rad.
const LEAD_ANGLE: f64 = 0.18;

fn plan(course: &Course) -> Vec<Waypoint> {
    let top = course
        .gates
        .iter()
        .map(|g| g.pole_height)
        .fold(0.0, f64::max);
    let z_safe = top + SAFE_CLEARANCE + 0.5;
    let mut out = Vec::new();
    for (arc, dir) in course.arc_direction.iter().enumerate() {
        let gates = &course.gates[course.arc_gates(arc)];
        let (Some(first), Some(last)) = (gates.first(), gates.last()) else {
            continue;
        };
        let z_of = |g: &crate::sim::course::Gate| (g.corridor_low + g.pole_height) / 2.0 - 0.1;
        let start = first.angle - dir * LEAD_ANGLE;
        out.push(Waypoint {
            phi: start,
            r: first.radius,
            z: z_safe,
        });
        out.push(Waypoint {
            phi: start,
            r: first.radius,
            z: z_of(first),
        });
        for g in gates {
            out.push(Waypoint {
                phi: g.angle,
                r: g.radius,
                z: z_of(g),
            });
        }
        let end = last.angle + dir * LEAD_ANGLE;
        out.push(Waypoint {
            phi: end,
            r: last.radius,
            z: z_of(last),
        });
        out.push(Waypoint {
            phi: end,
            r: last.radius,
            z: z_safe,
        });
    }
    out
}

impl ScriptedOperator {
    /// An operator of `style` for `course`.
    pub fn new(style: Style, course: &Course) -> Self {
        Self {
            style,
            plan: plan(course),
            segment: 0,
            carrot: None,
            last_target: None,
            filtered: [0.0; 4],
        }
    }

    /// Its style.
    pub fn style(&self) -> Style {
        self.style
    }

    /// Carrot speed along the path, m/s.
    fn speed(&self) -> f64 {
        match self.style {
            Style::Smooth => 0.9,
            Style::Aggressive => 2.5,
        }
    }

    /// Advance the carrot by `dt` along the plan.
    fn advance(&mut self, current: Waypoint, dt: f64) -> Waypoint {
        if self.carrot.is_none() {
            // First lift the bucket where it is, clear of every pole.
            let z_safe = self.plan.first().map_or(current.z, |w| w.z.max(current.z));
            self.plan.insert(
                0,
                Waypoint {
                    z: z_safe,
                    ..current
                },
            );
        }
        let mut c = *self.carrot.get_or_insert(current);
        let mut budget = self.speed() * dt;
        while budget > 0.0 && self.segment < self.plan.len() {
            let w = self.plan[self.segment];
            let r_mid = 0.5 * (c.r + w.r);
            let d = ((r_mid * (w.phi - c.phi)).powi(2) + (w.r - c.r).powi(2) + (w.z - c.z).powi(2))
                .sqrt();
            if d <= budget {
                c = w;
                budget -= d;
                self.segment += 1;
            } else {
                let f = budget / d;
                c = Waypoint {
                    phi: c.phi + f * (w.phi - c.phi),
                    r: c.r + f * (w.r - c.r),
                    z: c.z + f * (w.z - c.z),
                };
                budget = 0.0;
            }
        }
        self.carrot = Some(c);
        c
    }

    /// Setpoints for the next step of `sim`.
    pub fn act_in(&mut self, sim: &Sim) -> Setpoints {
        self.act(&Observation::of(sim), sim.config().dt)
    }

    /// Setpoints for this step, from an observation, `dt` s after the last.
    pub fn act(&mut self, obs: &Observation<'_>, dt: f64) -> Setpoints {
        let q: [f64; 4] = std::array::from_fn(|i| obs.joints[i].angle);
        let here = Waypoint {
            phi: q[0],
            r: obs.tip[0].hypot(obs.tip[1]),
            z: obs.tip[2],
        };
        // Do not let the carrot run away from a machine that lags behind.
        let lag = self
            .carrot
            .map_or(0.0, |c| ((c.phi - here.phi) * here.r).hypot(c.z - here.z));
        let c = if lag > 1.5 {
            self.carrot.unwrap_or(here)
        } else {
            self.advance(here, dt)
        };
        let arm = solve_arm(Vector2::new(c.r, c.z), BUCKET_ANGLE)
            .or_else(|| solve_arm(Vector2::new(c.r.min(8.3), c.z), BUCKET_ANGLE));
        let Some(arm) = arm else {
            return Setpoints::default();
        };
        let mut target = [c.phi, arm[0], arm[1], arm[2]];
        for i in 1..4 {
            target[i] = target[i].clamp(JOINT_LIMITS[i][0] + 0.02, JOINT_LIMITS[i][1] - 0.02);
        }
        let ff: [f64; 4] = match self.last_target {
            Some(prev) => std::array::from_fn(|i| (target[i] - prev[i]) / dt),
            None => [0.0; 4],
        };
        self.last_target = Some(target);
        let max_speed = crate::sim::hydraulics::HydraulicSpec::default().max_speed;
        let u: [f64; 4] = std::array::from_fn(|i| {
            let e = target[i] - q[i];
            match self.style {
                Style::Smooth => ((1.8 * e + ff[i]) / max_speed[i]).clamp(-0.7, 0.7),
                Style::Aggressive => {
                    if e.abs() > 0.015 {
                        e.signum()
                    } else {
                        0.0
                    }
                }
            }
        });
        if self.style == Style::Smooth {
            let a = 1.0 - (-dt / 0.25f64).exp();
            for (f, target) in self.filtered.iter_mut().zip(u) {
                *f += (target - *f) * a;
            }
            Setpoints::new(self.filtered)
        } else {
            Setpoints::new(u)
        }
    }
}
