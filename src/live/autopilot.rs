//! A session the server drives from a trained policy (`hello.pilot`): the
//! policy's [`PolicyPilot`] fed on the tick thread from the simulator's own
//! output, step by step, instead of the client's setpoints.
//!
//! Pure, like the session that holds it: before each step it gets the
//! latest [`StepOutput`] and gives the setpoints of that step — the ones of
//! the pilot's latest action, held between actions (it acts at 10 Hz after
//! turning the dial and waiting for the engine). It is done once the pilot
//! has [`finished`](PolicyPilot::finished) (every goal, or its step limit)
//! and its last action has been held for a whole control period, as in
//! training.

use super::policies::OfferedPolicy;
use crate::ppo::pilot::PolicyPilot;
use crate::ppo::PpoError;
use crate::sim::{Course, Setpoints, SimEvent, StepOutput};

/// A policy driving one session attempt.
#[derive(Debug, Clone)]
pub(crate) struct Autopilot {
    name: String,
    pilot: PolicyPilot,
    /// The setpoints of the latest action, applied until the next.
    held: Setpoints,
    /// Simulated time of the latest action, s.
    acted_at: f64,
    /// One action's length, s.
    period: f64,
}

impl Autopilot {
    /// `policy` driving a session on `course` with physics step `dt`, s.
    pub(crate) fn new(policy: &OfferedPolicy, course: Course, dt: f64) -> Result<Self, PpoError> {
        let pilot = PolicyPilot::new(&policy.file, course)?;
        Ok(Self {
            name: policy.name.clone(),
            period: pilot.config().control_every as f64 * dt,
            pilot,
            held: Setpoints::default(),
            acted_at: 0.0,
        })
    }

    /// The policy's name.
    pub(crate) fn name(&self) -> &str {
        &self.name
    }

    /// The setpoints of the step after `o` (the simulator's latest output).
    pub(crate) fn setpoints(&mut self, o: &StepOutput) -> Setpoints {
        // The step's exercise events first: they move a `gates` policy's
        // goal (idempotent, should the same output come twice).
        for e in &o.events {
            if let SimEvent::Exercise { event } = e {
                self.pilot.on_exercise_event(event);
            }
        }
        if let Some(sp) =
            self.pilot
                .on_state(o.time, &o.joints, o.tip, &o.bodies, o.metrics.engine_rpm)
        {
            self.held = sp;
            self.acted_at = o.time;
        }
        self.held
    }

    /// Whether the policy is done with the session at simulated time `time`.
    pub(crate) fn done(&self, time: f64) -> bool {
        self.pilot.finished() && time + 1e-9 >= self.acted_at + self.period
    }
}

/// A policy of `max_steps` actions whose mean action is `bias` (untrained,
/// four hidden units: tests only).
#[cfg(test)]
pub(crate) fn test_policy(max_steps: usize, bias: [f64; 4]) -> OfferedPolicy {
    use crate::ppo::excavator::ExcavatorConfig;
    use crate::ppo::{Hyper, Learner, PolicyFile};
    let hyper = Hyper {
        hidden: vec![4],
        ..Hyper::default()
    };
    let learner = Learner::new(19, 4, hyper, 3);
    let env = ExcavatorConfig {
        max_steps,
        ..Default::default()
    };
    let mut file = PolicyFile::from_learner(&learner, serde_json::to_value(&env).expect("json"));
    if let Some(last) = file.actor.last_mut() {
        last.b = bias.to_vec();
    }
    OfferedPolicy::new("p", file).expect("a policy")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{Sim, SimConfig};

    #[test]
    fn it_turns_the_dial_waits_for_the_engine_then_acts_and_holds_to_its_limit() {
        let mut sim = Sim::new(SimConfig::default(), 2).expect("sim");
        let dt = sim.config().dt;
        let mut ap = Autopilot::new(
            &test_policy(5, [0.6, 0.0, 0.0, 0.0]),
            sim.course().clone(),
            dt,
        )
        .expect("pilot");
        let first = ap.setpoints(sim.output());
        assert_eq!(first.as_array(), [0.0; 4], "sticks still at first");
        assert_eq!(first.engine_speed, Some(1_800.0), "the dial turned");
        let mut first_action = None;
        let mut steps = 0u64;
        while !ap.done(sim.output().time) {
            let sp = ap.setpoints(sim.output());
            if first_action.is_none() && sp.swing > 0.3 {
                first_action = Some((sim.output().time, sim.output().joints[0].angle));
            }
            sim.step(&sp);
            steps += 1;
            assert!(steps < 60 * 30, "the pilot finishes");
        }
        let (started, swing) = first_action.expect("it acted");
        assert!(
            sim.output().metrics.engine_rpm > 1_700.0,
            "after the engine"
        );
        // Five actions of six steps each, the last one held whole.
        let acted = sim.output().time - started;
        assert!((acted - 5.0 * 6.0 * dt).abs() < 1.5 * dt, "{acted}");
        let swung = sim.output().joints[0].angle - swing;
        assert!(swung > 1e-3, "the policy swung left: {swung}");
    }

    /// The committed `dynamic+safety` policy (trained under the exercise's
    /// `gates` rule) drives its course to the end as a live pilot: its goal
    /// follows the session's gates through the exercise events, as in
    /// training, and the session's own start (the dial turned, the engine
    /// waited for) does not throw it off.
    #[test]
    fn the_committed_policy_completes_its_course_as_a_pilot() {
        let (_, sim, mut ap) = pilot_to_the_end("dynamic-safety");
        let gates = sim.course().gates.len();
        assert_eq!(sim.next_gate(), gates, "the course completed");
        assert!(sim.output().done, "the session ended with it");
        // The last step's events (the last gate) reach the pilot too.
        ap.setpoints(sim.output());
        assert_eq!(ap.pilot.goals(), gates);
        assert!(ap.pilot.finished());
        assert_eq!(infractions(&sim), 0.0, "{:?}", sim.output().metrics);
    }

    /// The committed guided policy (`ppo guided`, the `ghost` observation)
    /// drives its course to the end as a live pilot, with no infraction:
    /// the pilot's pacing guide (started when the engine is up, told of
    /// the session's restarts) is the one it trained with.
    #[test]
    fn the_committed_guided_policy_completes_its_course_cleanly_as_a_pilot() {
        let (offered, sim, _) = pilot_to_the_end("dynamic-safety-guided");
        assert_eq!(
            offered.config.observation,
            crate::ppo::excavator::ObsKind::Ghost
        );
        assert_eq!(
            sim.next_gate(),
            sim.course().gates.len(),
            "the course completed"
        );
        assert_eq!(infractions(&sim), 0.0, "{:?}", sim.output().metrics);
        assert_eq!(sim.output().metrics.arc_restarts, 0.0);
    }

    /// With the guide's pace action the pilot paces its guide by the
    /// policy's fifth output, as the environment does: two policies alike
    /// but for that output's bias (+1, −1) act alike until the guide has
    /// moved, then apart (the guide they see moves at 2× or ½ the expert's
    /// pace); the same policy twice acts alike throughout.
    #[test]
    fn a_pilot_paces_its_guide_by_the_policys_fifth_action() {
        use crate::ppo::excavator::{ExcavatorConfig, GoalRule, ObsKind};
        use crate::ppo::{Hyper, Learner, PolicyFile};
        let paced = |pace: f64| {
            let hyper = Hyper {
                hidden: vec![8],
                ..Hyper::default()
            };
            let env = ExcavatorConfig {
                goal_rule: GoalRule::Gates,
                observation: ObsKind::Ghost,
                guide_pace: true,
                engine_speed: 1_133.0,
                max_steps: 400,
                ..ExcavatorConfig::default()
            };
            let learner = Learner::new(25, 5, hyper, 3);
            let mut file =
                PolicyFile::from_learner(&learner, serde_json::to_value(&env).expect("json"));
            if let Some(last) = file.actor.last_mut() {
                last.b[4] = pace;
            }
            OfferedPolicy::new("paced", file).expect("a policy")
        };
        let mut sim = Sim::new(SimConfig::default(), 1).expect("sim");
        let dt = sim.config().dt;
        let course = sim.course().clone();
        let mut pilots = [1.0, -1.0, 1.0]
            .map(|pace| Autopilot::new(&paced(pace), course.clone(), dt).expect("pilot"));
        let (mut alike_until, mut apart) = (None, false);
        for step in 0..60 * 60 {
            let out = sim.output().clone();
            let sp: Vec<[f64; 4]> = pilots
                .iter_mut()
                .map(|p| p.setpoints(&out).as_array())
                .collect();
            assert_eq!(sp[0], sp[2], "step {step}: the same policy twice");
            if sp[0] != sp[1] && !apart {
                apart = true;
                alike_until = Some(out.time);
            }
            // The machine is held still (the dial turned): only the
            // guides move.
            sim.step(&crate::sim::Setpoints::new([0.0; 4]).with_engine_speed(1_133.0));
        }
        let t = alike_until.expect("the paces set the guides apart");
        assert!(
            t > 3.0,
            "alike while the guide waits for the engine and hesitates ({t} s)"
        );
    }

    /// The committed policy `models/policies/NAME.json` piloting a session
    /// on its own course until it is done or the session ends.
    fn pilot_to_the_end(name: &str) -> (OfferedPolicy, Sim, Autopilot) {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join(format!("models/policies/{name}.json"));
        let file = crate::ppo::PolicyFile::load(&path).expect("the committed policy");
        let offered = OfferedPolicy::new(name, file).expect("it can pilot");
        let mut sim = Sim::new(SimConfig::default(), offered.config.course_seed).expect("sim");
        let mut ap =
            Autopilot::new(&offered, sim.course().clone(), sim.config().dt).expect("pilot");
        while !ap.done(sim.output().time) && !sim.output().done {
            let sp = ap.setpoints(sim.output());
            sim.step(&sp);
        }
        (offered, sim, ap)
    }

    /// The five infraction counters' sum (arc restarts left out).
    fn infractions(sim: &Sim) -> f64 {
        let m = &sim.output().metrics;
        m.poles_touched
            + m.poles_fell
            + m.balls_knocked
            + m.equipment_collisions
            + m.environment_collisions
    }
}
