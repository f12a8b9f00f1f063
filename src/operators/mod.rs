//! Scripted reference operators. They drive through the same [`Setpoints`]
//! a trainee uses and see only what a trainee sees: the machine's joint
//! state, the bucket teeth and the course (with the next gate, as the HUD
//! shows it).
//!
//! Both share one plan: for each arc, lift the bucket over the poles to the
//! arc's approach point, lower it into the corridor, sweep through the gates
//! along the arc, and lift out after the last one. The first arc starts
//! where the bucket rests, so the session opens with a low sweep, no lift
//! (as the real sessions' first path does). A carrot moves along that
//! path at the operator's preferred speed; inverse kinematics turns the
//! carrot into joint targets.
//! How the sticks are moved is the operator's [`SkillProfile`]
//! ([`skill`]): reaction delay, hand noise, gain, smoothing, coordination,
//! safety margin, attention lapses, speed and stroke. The named [`Style`]s
//! are profiles: `smooth` (an expert: proportional control with
//! feed-forward, all functions together, commands limited and low-pass
//! filtered), `aggressive` (the paper's task-reward-only policy: bang-bang
//! at full stroke, a fast carrot) and `novice`.

pub mod headless;
mod plan;
pub mod population;
pub mod skill;

use nalgebra::Vector2;

use std::collections::VecDeque;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub use skill::{draw_profiles, ControlLaw, SkillProfile, Style};

use crate::sim::kinematics::solve_arm;
use crate::sim::machine::{BUCKET_LENGTH, JOINT_LIMITS};
use crate::sim::{Course, JointState, Setpoints, Sim};
use plan::{judged_plan, safe_height, PlanStart, Waypoint};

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
    /// Arc restarts so far (the HUD shows them): an operator told the arc
    /// restarts goes back to its start.
    pub restarts: f64,
    /// Engine speed, rpm (`Engine RPM (%)`): an operator waits for the
    /// engine to run up after the key-on before touching the sticks.
    pub engine_rpm: f64,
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
            engine_rpm: out.metrics.engine_rpm,
            restarts: out.metrics.arc_restarts,
        }
    }
}

/// A trainee who passes no gate for this long gives up and ends the
/// session, s (real incomplete Vortex sessions end after two minutes or so,
/// not at the time limit).
pub const PATIENCE: f64 = 450.0;

/// Share of its setting the engine must reach before an operator starts.
pub const ENGINE_READY: f64 = 0.9;

/// Teeth angle held through the course: pointing nearly straight down, so
/// the bucket is narrow radially between the poles.
const BUCKET_ANGLE: f64 = -1.45;

/// The dial setting at which a profile's `speed` is the bucket's speed, rpm:
/// the economy setting the named profiles were calibrated at (the real
/// expert's, 1,133 rpm).
pub const PACE_REFERENCE_SETTING: f64 = 1_133.0;
/// Mixed into an operator's seed for its judgement stream
/// ([`ScriptedOperator`]'s `judgement`).
const JUDGEMENT_STREAM: u64 = 0x6a75_6467_6521;

/// A scripted operator.
#[derive(Debug, Clone)]
pub struct ScriptedOperator {
    profile: SkillProfile,
    plan: Vec<Waypoint>,
    segment: usize,
    carrot: Option<Waypoint>,
    last_target: Option<[f64; 4]>,
    filtered: [f64; 4],
    rng: ChaCha8Rng,
    /// What the operator saw, newest last: (time, joint angles, teeth).
    seen: VecDeque<(f64, [f64; 4], [f64; 3])>,
    /// Hand noise state per function, stroke.
    noise: [f64; 4],
    lapse: Option<Lapse>,
    /// Whether the engine has run up and the operator has taken the sticks.
    started: bool,
    /// When the engine had run up, s (the hesitation counts from there).
    ready_at: Option<f64>,
    /// The next gate at the last progress, and when that was, s.
    progress: (usize, f64),
    /// Whether the operator has given up.
    gave_up: bool,
    /// Arc restarts already acted on.
    restarts_seen: f64,
    /// Teeth height for moving over the poles, m ([`safe_height`]).
    lift_height: f64,
    /// Polar angle of every gate, rad (what a start must not sweep through).
    gate_angles: Vec<f64>,
    /// The operator's judgement of the arcs' radii: its own stream, so a
    /// profile without misjudgement drives exactly as before it existed
    /// and the hand noise and lapses draw the same numbers either way.
    judgement: ChaCha8Rng,
    /// The teeth angle the operator is turning the bucket to, rad from
    /// horizontal: from where it rests at the start to [`BUCKET_ANGLE`],
    /// at the operator's pace.
    teeth_angle: Option<f64>,
    /// Factor on the pace the profile gives (1: as the profile drives; a
    /// pacing guide whose pace a policy sets, `ppo::ghost`).
    pace_factor: f64,
}

/// An attention lapse in progress.
#[derive(Debug, Clone, Copy)]
struct Lapse {
    /// Simulated time it ends, s.
    until: f64,
    /// Command held meanwhile (zero, or one function pushed the wrong way).
    command: [f64; 4],
}

/// A standard normal deviate (Box–Muller), from the operator's own RNG.
fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1 = rng.random::<f64>().max(1e-300);
    let u2 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

impl ScriptedOperator {
    /// An operator of the named `style` for `course` (the named profiles
    /// have no noise and no lapses: their RNG is never drawn).
    pub fn new(style: Style, course: &Course) -> Self {
        Self::with_profile(style.profile(), course, 0)
    }

    /// An operator of the named `style` for `course` driving a machine whose
    /// dial somebody else holds at `engine_speed`, rpm (an offline run fixes
    /// it once per run): the style's profile with that setting in place of
    /// its own habit, so it takes the sticks once *that* engine is up (an
    /// operator waiting for its own 1,800 rpm at a dial of 1,133 would wait
    /// forever) and its hands' pace follows that setting's flow. At the
    /// style's own setting it is [`Self::new`] bit for bit.
    pub fn at_engine_speed(style: Style, course: &Course, engine_speed: f64) -> Self {
        let profile = SkillProfile {
            engine_speed,
            ..style.profile()
        };
        Self::with_profile(profile, course, 0)
    }

    /// An operator with `profile` for `course`; `seed` seeds its hand noise
    /// and lapses, and (through a stream of its own) its judgement of the
    /// arcs' radii.
    pub fn with_profile(profile: SkillProfile, course: &Course, seed: u64) -> Self {
        let mut judgement = ChaCha8Rng::seed_from_u64(seed ^ JUDGEMENT_STREAM);
        Self {
            plan: judged_plan(course, &profile, PlanStart::Session, &mut judgement),
            judgement,
            lift_height: safe_height(course, profile.safety_margin),
            gate_angles: course.gates.iter().map(|g| g.angle).collect(),
            teeth_angle: None,
            profile,
            segment: 0,
            carrot: None,
            last_target: None,
            filtered: [0.0; 4],
            started: false,
            ready_at: None,
            progress: (0, 0.0),
            gave_up: false,
            restarts_seen: 0.0,
            rng: ChaCha8Rng::seed_from_u64(seed),
            seen: VecDeque::new(),
            noise: [0.0; 4],
            lapse: None,
            pace_factor: 1.0,
        }
    }

    /// Drive at `factor` times the profile's pace from now on (1: the
    /// profile's own; finite and positive, else ignored).
    pub fn set_pace_factor(&mut self, factor: f64) {
        if factor.is_finite() && factor > 0.0 {
            self.pace_factor = factor;
        }
    }

    /// Whether the operator has given up: no gate passed for [`PATIENCE`]
    /// s. Headless sessions end then (status `ended`).
    pub fn gave_up(&self) -> bool {
        self.gave_up
    }

    /// Its profile.
    pub fn profile(&self) -> &SkillProfile {
        &self.profile
    }

    /// Where the operator means the teeth to be now, world, m: the carrot
    /// moving along its plan at its pace (held while the machine lags more
    /// than 1.5 m behind); `None` before it has taken the sticks.
    pub fn carrot(&self) -> Option<[f64; 3]> {
        self.carrot
            .map(|c| [c.r * c.phi.cos(), c.r * c.phi.sin(), c.z])
    }

    /// Advance the carrot by `dt` along the plan.
    fn advance(&mut self, current: Waypoint, dt: f64) -> Waypoint {
        if self.carrot.is_none() {
            if let Some(first) = self.plan.first().copied() {
                // A low start needs no gate between where the bucket rests
                // and the first arc's approach (the default layout: they
                // are side by side); with gates between, go over their
                // poles to it, as between arcs.
                let (lo, hi) = if current.phi < first.phi {
                    (current.phi, first.phi)
                } else {
                    (first.phi, current.phi)
                };
                let blocked = self.gate_angles.iter().any(|&a| a > lo && a < hi);
                if blocked && first.z < self.lift_height {
                    self.plan.insert(
                        0,
                        Waypoint {
                            z: self.lift_height,
                            ..first
                        },
                    );
                }
            }
            // First bring the bucket where it is up to the plan's first
            // height: clear of every pole after a restart or a start behind
            // gates, the corridor's at a clear start.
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
        let mut budget = self.pace() * dt;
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

    /// The bucket speed this operator drives at, m/s: the profile's speed
    /// at the economy setting, scaled with the pump flow of the operator's
    /// dial (flow ∝ engine speed, `sim::hydraulics`). A trainee's hands
    /// hold the sticks where habit puts them; at a higher setting the same
    /// stroke moves the functions faster, so the session goes faster — the
    /// trade-off of the dial (issue #13 §1).
    fn pace(&self) -> f64 {
        self.profile.speed * self.profile.engine_speed / PACE_REFERENCE_SETTING * self.pace_factor
    }

    /// Setpoints for the next step of `sim`.
    pub fn act_in(&mut self, sim: &Sim) -> Setpoints {
        self.act(&Observation::of(sim), sim.config().dt)
    }

    /// What the operator perceives now: the latest observation at least
    /// the reaction delay old.
    fn perceive(&mut self, obs: &Observation<'_>) -> ([f64; 4], [f64; 3]) {
        let q: [f64; 4] = std::array::from_fn(|i| obs.joints[i].angle);
        self.seen.push_back((obs.time, q, obs.tip));
        let horizon = obs.time - self.profile.reaction_delay;
        while self.seen.len() > 1 && self.seen.get(1).is_some_and(|s| s.0 <= horizon) {
            self.seen.pop_front();
        }
        self.seen.front().map_or((q, obs.tip), |s| (s.1, s.2))
    }

    /// The command the plan asks for, before the hand's noise and lapses.
    fn intended(&mut self, q: [f64; 4], tip: [f64; 3], dt: f64) -> [f64; 4] {
        let here = Waypoint {
            phi: q[0],
            r: tip[0].hypot(tip[1]),
            z: tip[2],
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
        // The bucket turns from its resting angle to the working one at the
        // operator's pace, the teeth moving no faster than the carrot: a
        // trainee does not slam the bucket over at full stroke as the
        // engine comes up (that read as the pump at its limit for the
        // first seconds of every session, which real starts do not show).
        let turn = self.pace() / BUCKET_LENGTH * dt;
        let teeth = self.teeth_angle.get_or_insert(q[1] + q[2] + q[3]);
        *teeth += (BUCKET_ANGLE - *teeth).clamp(-turn, turn);
        let teeth = *teeth;
        let arm = solve_arm(Vector2::new(c.r, c.z), teeth)
            .or_else(|| solve_arm(Vector2::new(c.r.min(8.3), c.z), teeth));
        let Some(arm) = arm else {
            return [0.0; 4];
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
        let p = &self.profile;
        let mut u: [f64; 4] = std::array::from_fn(|i| {
            let e = target[i] - q[i];
            match p.control {
                ControlLaw::Proportional => ((1.8 * p.gain * e + ff[i]) / max_speed[i])
                    .clamp(-p.stroke_limit, p.stroke_limit),
                ControlLaw::BangBang if e.abs() > 0.015 => e.signum() * p.stroke_limit,
                ControlLaw::BangBang => 0.0,
            }
        });
        if p.coordination < 1.0 {
            // The function furthest from its target gets the operator's
            // attention; the others only a share of it.
            let lead = (0..4)
                .max_by(|&a, &b| u[a].abs().total_cmp(&u[b].abs()))
                .unwrap_or(0);
            for (i, v) in u.iter_mut().enumerate() {
                if i != lead {
                    *v *= p.coordination;
                }
            }
        }
        u
    }

    /// Start, continue or end an attention lapse; the command held while
    /// one lasts.
    fn lapse(&mut self, time: f64, dt: f64) -> Option<[f64; 4]> {
        if let Some(l) = self.lapse {
            if time < l.until {
                return Some(l.command);
            }
            self.lapse = None;
        }
        if self.profile.lapse_rate <= 0.0
            || self.rng.random::<f64>() >= self.profile.lapse_rate * dt
        {
            return None;
        }
        // Exponentially distributed length around the profile's mean.
        let length = -self.profile.lapse_duration * self.rng.random::<f64>().max(1e-9).ln();
        let stroke = self.profile.stroke_limit;
        let mut command = [0.0; 4];
        match self.rng.random_range(0..3) {
            // Hands off the sticks.
            0 => {}
            // One function pushed the wrong way.
            1 => {
                let function = self.rng.random_range(0..4);
                let sign = if self.rng.random::<bool>() { 1.0 } else { -1.0 };
                command[function] = sign * stroke;
            }
            // Both sticks pulled back (boom down, stick in): the classic
            // confusion that folds the bucket toward the tracks.
            _ => {
                command[1] = -stroke;
                command[2] = -stroke;
            }
        }
        self.lapse = Some(Lapse {
            until: time + length,
            command,
        });
        Some(command)
    }

    /// Setpoints for this step, from an observation, `dt` s after the last.
    pub fn act(&mut self, obs: &Observation<'_>, dt: f64) -> Setpoints {
        if obs.restarts > self.restarts_seen {
            self.restarts_seen = obs.restarts;
            // The arc restarted (a missed or skipped gate): as a trainee
            // told so does, lift clear where the bucket is and go back to
            // the arc's approach, instead of sweeping on through gates that
            // no longer count.
            // Planning the arc again, the operator judges its radius again.
            let arc = obs.course.gates.get(obs.next_gate).map_or(0, |g| g.arc);
            self.plan = judged_plan(
                obs.course,
                &self.profile,
                PlanStart::Restart(arc),
                &mut self.judgement,
            );
            self.segment = 0;
            self.carrot = None;
            self.last_target = None;
        }
        if obs.next_gate != self.progress.0 {
            self.progress = (obs.next_gate, obs.time);
        } else if obs.time - self.progress.1 > PATIENCE {
            self.gave_up = true;
        }

        let (q, tip) = self.perceive(obs);
        let dial = self.profile.engine_speed;
        if !self.started {
            // Hands off the sticks until the engine has run up, and for
            // the operator's hesitation after that.
            if obs.engine_rpm < ENGINE_READY * dial && self.ready_at.is_none() {
                return Setpoints::new([0.0; 4]).with_engine_speed(dial);
            }
            let ready_at = *self.ready_at.get_or_insert(obs.time);
            if obs.time - ready_at < self.profile.start_hesitation {
                return Setpoints::new([0.0; 4]).with_engine_speed(dial);
            }
            self.started = true;
        }
        let mut u = self.intended(q, tip, dt);
        if let Some(held) = self.lapse(obs.time, dt) {
            u = held;
        }
        let p = &self.profile;
        if p.smoothing > 0.0 {
            let a = 1.0 - (-dt / p.smoothing).exp();
            for (f, target) in self.filtered.iter_mut().zip(u) {
                *f += (target - *f) * a;
            }
            u = self.filtered;
        }
        if p.noise_amplitude > 0.0 {
            // Ornstein–Uhlenbeck hand noise: stationary deviation
            // `noise_amplitude`, corner frequency `noise_bandwidth`.
            let theta = std::f64::consts::TAU * p.noise_bandwidth;
            let kick = p.noise_amplitude * (2.0 * theta * dt).sqrt();
            let decay = (-theta * dt).exp();
            for (n, v) in self.noise.iter_mut().zip(u.iter_mut()) {
                *n = *n * decay + kick * normal(&mut self.rng);
                *v += *n;
            }
        }
        Setpoints::new(u.map(|v| v.clamp(-1.0, 1.0))).with_engine_speed(dial)
    }
}

#[cfg(test)]
mod tests;
