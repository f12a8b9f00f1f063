//! A trained policy driving a live session: the same observation, goal rule
//! and control period as in training, fed from the protocol's `state`
//! frames (`excaval drive --policy`) or, in a session the server pilots
//! (`hello.pilot`), from the simulator's output on the tick thread
//! (`live::autopilot`).

use super::checkpoint::{Policy, PolicyFile};
use super::excavator::ExcavatorConfig;
use super::ghost::{expert, Ghost};
use super::observe::{
    gates_goal, observation, tracked_points, GoalRule, GoalTracker, ObsInput, ObsKind,
};
use super::PpoError;
use crate::operators::Observation;
use crate::sim::{BodyPose, Course, ExerciseEvent, JointState, Setpoints};

/// The policy and where its episode stands.
#[derive(Debug, Clone)]
pub struct PolicyPilot {
    policy: Policy,
    config: ExcavatorConfig,
    course: Course,
    /// The `ball` rule's goals.
    goals: GoalTracker,
    /// The `gates` rule's: the session's next gate, as its exercise events
    /// move it ([`PolicyPilot::on_exercise_event`]).
    next_gate: usize,
    /// The `gates` rule's: which gates the session has passed.
    met: Vec<bool>,
    /// The `ghost` observation's pacing guide, from the moment the engine
    /// is up (as training's warm-up ends).
    ghost: Option<Ghost>,
    /// Arc restarts the session's events have told of.
    restarts: f64,
    /// Whether the session's events have told of the exercise's completion
    /// (on a course with a finish, the set-down after the last gate).
    completed: bool,
    /// Tracked points and time at the last action.
    last: Option<([[f64; 3]; 3], f64)>,
    actions: usize,
    running: bool,
}

impl PolicyPilot {
    /// Whether `file` can pilot a session: its environment settings parse
    /// and validate, and its shapes fit them (the observation width of its
    /// `observation`, four actions and the guide's pace with
    /// `guide_pace`). Returns those settings.
    pub fn check(file: &PolicyFile) -> Result<ExcavatorConfig, PpoError> {
        let config = file.env_config()?;
        let policy = file.policy()?;
        let width = config.observation.width();
        let actions = 4 + usize::from(config.guide_pace);
        if policy.obs_dim() != width || file.act_dim != actions {
            return Err(PpoError::Config(format!(
                "the policy takes {} observations and gives {} actions; a `{}` observation is {width} wide and the excavator has 4 functions{}",
                policy.obs_dim(),
                file.act_dim,
                config.observation.name(),
                if config.guide_pace { " and the guide's pace" } else { "" }
            )));
        }
        Ok(config)
    }

    /// A pilot for a session on `course` ([`PolicyPilot::check`] first).
    pub fn new(file: &PolicyFile, course: Course) -> Result<Self, PpoError> {
        let config = Self::check(file)?;
        Ok(Self {
            policy: file.policy()?,
            config,
            met: vec![false; course.gates.len()],
            course,
            goals: GoalTracker::default(),
            next_gate: 0,
            ghost: None,
            restarts: 0.0,
            completed: false,
            last: None,
            actions: 0,
            running: false,
        })
    }

    /// The environment settings the policy was trained in.
    pub fn config(&self) -> &ExcavatorConfig {
        &self.config
    }

    /// Goals reached: under the `ball` rule the gate centres come within
    /// its radius, under `gates` the gates the session has passed.
    pub fn goals(&self) -> usize {
        match self.config.goal_rule {
            GoalRule::Ball => self.goals.reached,
            GoalRule::Gates => self.met.iter().filter(|m| **m).count(),
        }
    }

    /// One of the session's exercise events (a `state` frame does not say
    /// which gate is next; the events do, and are never dropped): a gate
    /// passed makes the one after it the `gates` rule's goal, an arc
    /// restart sends it back to the arc's first gate, as the simulator's
    /// exercise does. The `ball` rule ignores them.
    pub fn on_exercise_event(&mut self, event: &ExerciseEvent) {
        match *event {
            ExerciseEvent::GatePassed { gate } => {
                if let Some(m) = self.met.get_mut(gate) {
                    *m = true;
                }
                self.next_gate = gate + 1;
            }
            ExerciseEvent::ArcRestarted { arc, .. } => {
                self.next_gate = self.course.arc_gates(arc).start;
                self.restarts += 1.0;
            }
            ExerciseEvent::ExerciseCompleted => self.completed = true,
            _ => {}
        }
    }

    /// The current goal, world, m (once every gate is reached, the finish
    /// on a course with one, else the last gate).
    pub fn goal(&self) -> [f64; 3] {
        match self.config.goal_rule {
            GoalRule::Ball => self.goals.goal(&self.course),
            GoalRule::Gates => gates_goal(&self.course, self.next_gate),
        }
    }

    /// Actions taken.
    pub fn actions(&self) -> usize {
        self.actions
    }

    /// Every goal reached (the `gates` rule: the course completed, on a
    /// course with a finish the set-down too), or the episode's step limit
    /// used up.
    pub fn finished(&self) -> bool {
        let done = match self.config.goal_rule {
            GoalRule::Ball => self.goals.done(&self.course),
            GoalRule::Gates => {
                self.next_gate >= self.course.gates.len()
                    && (self.completed || self.course.finish().is_none())
            }
        };
        done || self.actions >= self.config.max_steps
    }

    /// One `state` frame (and the engine speed of the latest `score`
    /// frame, rpm): the setpoints to send when an action is due. Until the
    /// engine runs at the policy's setting it holds the sticks still with
    /// the dial turned, as training's warm-up does.
    pub fn on_state(
        &mut self,
        time: f64,
        joints: &[JointState; 4],
        tip: [f64; 3],
        bodies: &[BodyPose],
        engine_rpm: f64,
    ) -> Option<Setpoints> {
        let setting = self.config.engine_speed;
        if !self.running {
            if engine_rpm >= 0.98 * setting && time >= 1.0 {
                self.running = true;
                if self.config.observation == ObsKind::Ghost {
                    self.ghost = Some(Ghost::new(expert(&self.course, setting)));
                }
            } else {
                return Some(Setpoints::new([0.0; 4]).with_engine_speed(setting));
            }
        }
        let period = self.config.control_every as f64 * crate::sim::SimConfig::default().dt;
        let now = tracked_points(bodies, tip);
        let Some((prev, at)) = self.last else {
            self.last = Some((now, time));
            return None;
        };
        if time + 1e-9 < at + period || self.finished() {
            return None;
        }
        if self.config.goal_rule == GoalRule::Ball {
            self.goals
                .update(&self.course, &tip, self.config.goal_radius);
        }
        let next_gate = self.next_gate;
        let restarts = self.restarts;
        let ghost = self.ghost.as_mut().map(|g| {
            g.act(
                &Observation {
                    course: &self.course,
                    time,
                    joints,
                    tip,
                    next_gate,
                    restarts,
                    engine_rpm,
                },
                time - at,
            );
            g.position(tip)
        });
        let obs = observation(
            self.config.observation,
            &ObsInput {
                bodies,
                joints,
                tip,
                prev,
                dt: time - at,
                goal: self.goal(),
                ghost: ghost.unwrap_or(tip),
            },
        );
        self.last = Some((now, time));
        self.actions += 1;
        let a = self.policy.act(&obs);
        if self.config.guide_pace {
            // The guide moves on at the pace this action sets, as the
            // environment's does after a step.
            if let Some(ghost) = self.ghost.as_mut() {
                ghost.set_pace(a.get(4).copied().unwrap_or(0.0));
            }
        }
        Some(Setpoints::new(std::array::from_fn(|k| {
            a.get(k).copied().unwrap_or(0.0)
        })))
    }

    #[cfg(test)]
    fn tip_seen(&self) -> [f64; 3] {
        self.last.map_or([0.0; 3], |(points, _)| points[2])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ppo::excavator::ExcavatorConfig;
    use crate::ppo::observe::gate_centre;
    use crate::ppo::{Hyper, Learner};

    fn pilot(goal_rule: GoalRule) -> PolicyPilot {
        let hyper = Hyper {
            hidden: vec![4],
            ..Hyper::default()
        };
        let env = ExcavatorConfig {
            goal_rule,
            ..ExcavatorConfig::default()
        };
        let file = PolicyFile::from_learner(
            &Learner::new(19, 4, hyper, 1),
            serde_json::to_value(&env).expect("json"),
        );
        let course = Course::generate(&crate::sim::CourseParams::front_sweep(), 1).expect("course");
        PolicyPilot::new(&file, course).expect("a pilot")
    }

    #[test]
    fn a_gates_pilot_aims_at_the_sessions_next_gate_as_its_events_move_it() {
        let mut p = pilot(GoalRule::Gates);
        let course = p.course.clone();
        let centre = |g| gate_centre(&course, g);
        assert_eq!(p.goal(), centre(0));
        p.on_exercise_event(&ExerciseEvent::GatePassed { gate: 0 });
        assert_eq!((p.goal(), p.goals()), (centre(1), 1));
        // Into the second gate of a two-gate arc, then a restart of it.
        let arc = (0..course.params.arcs)
            .find(|&a| course.arc_gates(a).len() >= 2 && course.arc_gates(a).start > 0)
            .expect("an arc of two gates after the first");
        let gates = course.arc_gates(arc);
        p.on_exercise_event(&ExerciseEvent::GatePassed { gate: gates.start });
        assert_eq!(p.goal(), centre(gates.start + 1));
        p.on_exercise_event(&ExerciseEvent::ArcRestarted {
            arc,
            expected_gate: gates.start + 1,
        });
        assert_eq!(
            p.goal(),
            centre(gates.start),
            "back to the arc's first gate"
        );
        assert_eq!(p.goals(), 2, "a gate once passed stays passed");
        assert!(!p.finished());
        for g in 0..course.gates.len() {
            p.on_exercise_event(&ExerciseEvent::GatePassed { gate: g });
        }
        assert!(p.finished(), "the course completed");
        assert_eq!(p.goals(), course.gates.len());
        assert_eq!(p.goal(), centre(course.gates.len() - 1), "the last gate");
    }

    /// Guards the final path for a piloted session (docs/SIMULATOR.md,
    /// "The final path"): after the last gate a pilot on a course with a
    /// finish aims at the finish and is not done until the set-down.
    #[test]
    fn a_gates_pilot_on_a_course_with_a_finish_aims_there_until_the_set_down() {
        let mut p = pilot(GoalRule::Gates);
        let params = crate::sim::CourseParams {
            return_to_start: true,
            ..crate::sim::CourseParams::default()
        };
        p.course = Course::generate(&params, 1).expect("course");
        let f = p.course.finish().expect("a finish");
        for g in 0..p.course.gates.len() {
            p.on_exercise_event(&ExerciseEvent::GatePassed { gate: g });
        }
        assert!(!p.finished(), "every gate passed, the bucket not set down");
        let goal = p.goal();
        let off = crate::sim::course::wrap_angle(goal[1].atan2(goal[0]) - f.angle);
        assert!(off.abs() < 1e-12, "{off}");
        assert!((goal[0].hypot(goal[1]) - f.radius).abs() < 1e-12);
        assert!(goal[2] < crate::sim::course::SET_DOWN_HEIGHT);
        p.on_exercise_event(&ExerciseEvent::ExerciseCompleted);
        assert!(p.finished());
    }

    #[test]
    fn a_ball_pilot_ignores_the_exercise_events() {
        let mut p = pilot(GoalRule::Ball);
        let first = p.goal();
        p.on_exercise_event(&ExerciseEvent::GatePassed { gate: 0 });
        assert_eq!((p.goal(), p.goals()), (first, 0));
    }

    /// The settings of a `ghost` pilot (gates rule, 1,133 rpm), the guide's
    /// pace as an action or not.
    fn ghost_env(guide_pace: bool) -> ExcavatorConfig {
        ExcavatorConfig {
            goal_rule: GoalRule::Gates,
            observation: ObsKind::Ghost,
            engine_speed: 1_133.0,
            guide_pace,
            ..ExcavatorConfig::default()
        }
    }

    /// An untrained policy of `width` observations and `actions` actions
    /// for `env`.
    fn untrained(width: usize, actions: usize, env: &ExcavatorConfig) -> PolicyFile {
        let hyper = Hyper {
            hidden: vec![4],
            ..Hyper::default()
        };
        PolicyFile::from_learner(
            &Learner::new(width, actions, hyper, 1),
            serde_json::to_value(env).expect("json"),
        )
    }

    #[test]
    fn a_ghost_pilot_runs_the_guide_once_the_engine_is_up_and_counts_restarts() {
        let env = ghost_env(false);
        let file = |width| untrained(width, 4, &env);
        assert!(PolicyPilot::check(&file(22)).is_err(), "a guide is 3 more");
        let mut sim = crate::sim::Sim::new(crate::sim::SimConfig::default(), 1).expect("sim");
        let mut p = PolicyPilot::new(&file(25), sim.course().clone()).expect("a pilot");
        let mut driver =
            crate::operators::ScriptedOperator::new(crate::operators::Style::Smooth, sim.course());
        for _ in 0..600 {
            let o = sim.output();
            p.on_state(o.time, &o.joints, o.tip, &o.bodies, o.metrics.engine_rpm);
            let sp = driver.act_in(&sim);
            sim.step(&sp);
        }
        let tip = p.tip_seen();
        let guide = p
            .ghost
            .as_ref()
            .expect("the guide runs once the engine is up");
        assert_ne!(guide.position(tip), tip, "it has taken the sticks");
        p.on_exercise_event(&ExerciseEvent::ArcRestarted {
            arc: 0,
            expected_gate: 0,
        });
        assert_eq!(p.restarts, 1.0, "the guide is told of the restart");
    }

    #[test]
    fn a_pilot_with_the_guide_pace_takes_five_actions_and_only_then() {
        let env = ghost_env(true);
        assert!(
            PolicyPilot::check(&untrained(25, 4, &env)).is_err(),
            "the pace is missing"
        );
        assert_eq!(
            PolicyPilot::check(&untrained(25, 5, &env)).expect("fits"),
            env
        );
        let extra = untrained(25, 5, &ghost_env(false));
        assert!(
            PolicyPilot::check(&extra).is_err(),
            "a fifth action without the pace"
        );
    }
}
