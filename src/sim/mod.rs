//! The authoritative excavator simulator with the Arc Swipe exercise.
//!
//! [`Sim::step`] advances exactly one fixed step (`dt`, 1/60 s by default):
//! it never reads the clock and does no I/O, so the same seed and setpoint
//! sequence give bit-identical outputs (rapier's `enhanced-determinism`).
//!
//! One step: sanitise setpoints → valves and pump share flow → each joint's
//! servo reference integrates its speed command (held within a small band of
//! the actual angle, as a relief valve stalls a cylinder) → rapier step →
//! actuator loads from the new poses → pump load → engine → infractions →
//! exercise progress → metrics → rubric.

pub mod config;
pub mod convert;
pub mod course;
pub mod engine;
pub mod exercise;
pub mod gate;
pub mod hydraulics;
pub mod infractions;
pub mod kinematics;
pub mod loads;
pub mod machine;
pub mod metrics;
pub mod multibody;
pub mod props;
mod step;
pub mod track_load;
pub mod world;

use serde::{Deserialize, Serialize};

pub use config::ConfigError;
pub use course::{Course, CourseParams, GateKind};
pub use exercise::ExerciseEvent;
pub use infractions::Infraction;
pub use metrics::Metrics;
pub use world::{BodyId, BodyPose};

use crate::rubric::Rubric;
use engine::{Engine, EngineSpec};
use exercise::Progress;
use hydraulics::{HydraulicSpec, Valves};
use infractions::Episode;
use metrics::{IdleTracker, RunningMean};
use world::World;

/// Physics steps between two recorded samples (10 Hz at the default 60 Hz
/// step): the rate live sessions store and send `score` frames at, and the
/// rate headless sessions and populations record at — one rate, so stored
/// sessions of every source look alike.
pub const RECORD_EVERY: u64 = 6;
/// Physics steps between two `state` frames of a live session (30 Hz).
pub const STATE_EVERY: u64 = 2;

/// Simulator configuration. In a configuration file any field of any
/// section may be omitted (it keeps its default) and an unknown field is an
/// error; [`SimConfig::validate`] checks every field's domain.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimConfig {
    /// Physics step, s.
    pub dt: f64,
    /// Course layout parameters.
    pub course: CourseParams,
    /// Hydraulic constants.
    pub hydraulics: HydraulicSpec,
    /// Engine constants.
    pub engine: EngineSpec,
    /// The session ends when exercise time reaches this, s.
    pub max_exercise_time: f64,
    /// The exercise fails, and the session ends, when this many pole
    /// touches have been counted; 0 never (the default). Vortex's Arc
    /// Swipe appears to end at the fifth (docs/SIMULATOR.md, "The fifth
    /// pole touch"): 5 is that rule.
    pub fail_at_pole_touches: usize,
    /// Initial joint coordinates `[swing, boom, stick, bucket]`, rad.
    pub initial_joints: [f64; 4],
    /// Servo stiffness (1/s²) and damping (1/s) per joint.
    pub servo_gains: [(f64, f64); 4],
    /// Band around the actual angle that the servo reference may lead, rad.
    pub servo_lead: f64,
    /// rapier solver iterations (substeps) per step.
    pub solver_iterations: usize,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            dt: 1.0 / 60.0,
            course: CourseParams::default(),
            hydraulics: HydraulicSpec::default(),
            engine: EngineSpec::default(),
            max_exercise_time: 1_800.0,
            fail_at_pole_touches: 0,
            // Swing 0, boom raised, stick in, bucket curled: a travel pose.
            initial_joints: [0.0, 0.55, -1.75, -1.2],
            servo_gains: [(2500.0, 100.0); 4],
            servo_lead: 0.05,
            // Two substeps hold the arm and the props as well as rapier's
            // default four (the tests pass either way) at about half the
            // multibody cost, which dominates a step.
            solver_iterations: 2,
        }
    }
}

/// Errors building a simulator.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A configuration value is out of range.
    #[error("invalid simulator configuration: {0}")]
    Config(String),
    /// A field of the configuration is outside its domain.
    #[error("invalid simulator configuration: {0}")]
    Invalid(#[from] ConfigError),
}

/// Operator joystick setpoints, each in [−1, 1]: positive swings left
/// (counter-clockwise seen from above), raises the boom, extends the stick
/// (away from the cab; negative pulls it in) and opens (dumps) the bucket;
/// each sign is the sign of the joint coordinate's change
/// (`docs/SIMULATOR.md`, frames).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Setpoints {
    /// Swing, + counter-clockwise.
    pub swing: f64,
    /// Boom, + up.
    pub boom: f64,
    /// Stick, + out (joint angle increases).
    pub stick: f64,
    /// Bucket, + dump (joint angle increases).
    pub bucket: f64,
    /// The engine-speed dial, rpm, snapped to its nearest detent
    /// ([`EngineSpec::speed_settings`]); `None` leaves the dial where it is
    /// (the dial is a latched control, the sticks are not).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub engine_speed: Option<f64>,
}

impl Setpoints {
    /// All four sticks at once, in function order; the dial untouched.
    pub fn new(v: [f64; 4]) -> Self {
        Self {
            swing: v[0],
            boom: v[1],
            stick: v[2],
            bucket: v[3],
            engine_speed: None,
        }
    }

    /// These sticks with the dial turned to `rpm`.
    pub fn with_engine_speed(self, rpm: f64) -> Self {
        Self {
            engine_speed: Some(rpm),
            ..self
        }
    }

    /// `self`, newer, replacing `older` before a step read it: the sticks
    /// are the newest, the dial the newest that was turned (so a dial turn
    /// is never lost to a later message that leaves the dial alone).
    pub fn superseding(self, older: &Setpoints) -> Self {
        Self {
            engine_speed: self.engine_speed.or(older.engine_speed),
            ..self
        }
    }

    /// In function order.
    pub fn as_array(&self) -> [f64; 4] {
        [self.swing, self.boom, self.stick, self.bucket]
    }

    /// Clamp to [−1, 1] with NaN → 0; the flag says whether anything had to
    /// change (such setpoints are counted and never reach the physics raw).
    pub fn sanitized(&self) -> ([f64; 4], bool) {
        let mut bad = false;
        let v = self.as_array().map(|x| {
            if x.is_nan() {
                bad = true;
                0.0
            } else {
                if !(-1.0..=1.0).contains(&x) {
                    bad = true;
                }
                x.clamp(-1.0, 1.0)
            }
        });
        (v, bad)
    }
}

/// Joint state of one function.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct JointState {
    /// Joint coordinate, rad.
    pub angle: f64,
    /// Joint speed, rad/s.
    pub speed: f64,
    /// Actuator torque, N·m.
    pub torque: f64,
}

/// Something that happened in a step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum SimEvent {
    /// An infraction started; `index` is the pole or ball, when there is one.
    Infraction {
        /// Kind.
        infraction: Infraction,
        /// Pole or ball index.
        index: Option<usize>,
    },
    /// Exercise progress.
    Exercise {
        /// What happened.
        event: ExerciseEvent,
    },
    /// The session ended.
    Ended {
        /// Why.
        reason: EndReason,
    },
}

impl SimEvent {
    /// The event's kind as stored and streamed: `infraction`, `exercise`
    /// or `ended`.
    pub fn kind(&self) -> &'static str {
        match self {
            SimEvent::Infraction { .. } => "infraction",
            SimEvent::Exercise { .. } => "exercise",
            SimEvent::Ended { .. } => "ended",
        }
    }
}

/// Why a session ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EndReason {
    /// Every gate was passed.
    Completed,
    /// `max_exercise_time` was reached.
    TimeUp,
    /// The exercise failed: `fail_at_pole_touches` poles were touched.
    Failed,
}

/// Output of one step.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct StepOutput {
    /// Steps taken since reset.
    pub step: u64,
    /// Simulated time, s.
    pub time: f64,
    /// Swing, boom, stick, bucket.
    pub joints: [JointState; 4],
    /// Bucket teeth position, world, m (the teeth share the orientation of
    /// the bucket body in `bodies`).
    pub tip: [f64; 3],
    /// Pose of every moving body, world.
    pub bodies: Vec<BodyPose>,
    /// Every metric after this step.
    pub metrics: Metrics,
    /// Events of this step.
    pub events: Vec<SimEvent>,
    /// Whether the session has ended.
    pub done: bool,
}

/// Infraction trackers.
#[derive(Debug, Clone, Default)]
struct Infractions {
    pole_touch: Vec<Episode>,
    pole_fell: Vec<bool>,
    ball_knocked: Vec<bool>,
    /// Props (pole `i`, ball `i`) asleep at the previous check: asleep then
    /// and now, a prop has not moved (falling asleep takes rapier seconds of
    /// rest), so its fall and knock checks can be skipped, exactly.
    props_asleep: Vec<(bool, bool)>,
    equipment: Episode,
    environment: Episode,
    counts: [u32; 5],
}

/// Engine and operator accumulators.
#[derive(Debug, Clone, Default)]
struct Accumulators {
    power: RunningMean,
    torque: RunningMean,
    rpm: RunningMean,
    fuel_litres: f64,
    idle: IdleTracker,
    rejected: u64,
}

/// The simulator of one session.
#[derive(Clone)]
pub struct Sim {
    config: SimConfig,
    rubric: std::sync::Arc<Rubric>,
    course: Course,
    world: World,
    valves: Valves,
    engine: Engine,
    servo_ref: [f64; 4],
    servo_speed: [f64; 4],
    last_speed: [f64; 4],
    progress: Progress,
    infractions: Infractions,
    acc: Accumulators,
    /// The rubric's stream, stepped once per physics step: the session's
    /// score and each step's delta come from it alone.
    scoring: crate::rubric::RubricState,
    ball_rest: Vec<nalgebra::Point3<f64>>,
    out: StepOutput,
}

/// A saved simulator state; [`Sim::restore`] continues from it bit for bit.
#[derive(Clone)]
pub struct Snapshot(Box<Sim>);

impl Sim {
    /// A simulator of the Arc Swipe course drawn from `seed`; a
    /// configuration outside its domain ([`SimConfig::validate`]) is an
    /// error.
    pub fn new(config: SimConfig, seed: u64) -> Result<Self, SimError> {
        Self::with_rubric(config, Rubric::arc_swipe(), seed)
    }

    /// As [`Sim::new`] with a given rubric.
    pub fn with_rubric(
        config: SimConfig,
        rubric: std::sync::Arc<Rubric>,
        seed: u64,
    ) -> Result<Self, SimError> {
        config.validate()?;
        let course = Course::generate(&config.course, seed)?;
        let world = World::new(&course, &config);
        let n = course.pole_count();
        let ball_rest = world.ball_positions().collect();
        let mut sim = Self {
            scoring: rubric.start(),
            rubric,
            valves: Valves::default(),
            engine: Engine::new(&config.engine),
            servo_ref: config.initial_joints,
            servo_speed: [0.0; 4],
            last_speed: [0.0; 4],
            progress: Progress::new(&course),
            infractions: Infractions {
                pole_touch: vec![Episode::default(); n],
                pole_fell: vec![false; n],
                ball_knocked: vec![false; n],
                props_asleep: vec![(false, false); n],
                ..Infractions::default()
            },
            acc: Accumulators::default(),
            ball_rest,
            out: StepOutput::default(),
            course,
            world,
            config,
        };
        sim.refresh_output();
        Ok(sim)
    }

    /// Start over on the course drawn from `seed`, same configuration.
    pub fn reset(&mut self, seed: u64) -> Result<(), SimError> {
        *self = Self::with_rubric(self.config.clone(), self.rubric.clone(), seed)?;
        Ok(())
    }

    /// Save the whole state.
    pub fn snapshot(&self) -> Snapshot {
        Snapshot(Box::new(self.clone()))
    }

    /// Return to a saved state.
    pub fn restore(&mut self, snapshot: &Snapshot) {
        *self = (*snapshot.0).clone();
    }

    /// The course being driven.
    pub fn course(&self) -> &Course {
        &self.course
    }

    /// The configuration.
    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// The rubric in use.
    pub fn rubric(&self) -> &Rubric {
        &self.rubric
    }

    /// The latest output (after `new`, the initial state).
    pub fn output(&self) -> &StepOutput {
        &self.out
    }

    /// The rubric's assessment of the session so far (the stream every
    /// step fed; its total is the `score` metric).
    pub fn assessment(&self) -> crate::rubric::Assessment {
        self.scoring.assessment(&self.rubric)
    }

    /// Bodies rapier simulates this step (asleep props are not counted).
    pub fn awake_bodies(&self) -> usize {
        self.world.awake_bodies()
    }
}

/// What the valves asked of each joint servo in the last step.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct ServoCommand {
    /// Servo reference angles, rad.
    pub target: [f64; 4],
    /// Feed-forward speeds after flow sharing, rad/s.
    pub speed: [f64; 4],
}

impl Sim {
    /// The servo command of the last step (what the hydraulics asked for,
    /// beside what the joints did in [`StepOutput::joints`]).
    pub fn servo_command(&self) -> ServoCommand {
        ServoCommand {
            target: self.servo_ref,
            speed: self.servo_speed,
        }
    }

    /// Index of the next gate to pass (the gate count once complete).
    pub fn next_gate(&self) -> usize {
        self.progress.next_gate
    }

    /// Whether the exercise is complete: every gate passed and, on a
    /// course with a finish, the bucket set down there.
    pub fn exercise_complete(&self) -> bool {
        self.progress.complete(&self.course)
    }
}
