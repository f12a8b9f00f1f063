//! The pacing guide of the `ghost` observation: the scripted expert riding
//! along with the policy, its carrot shown, its setpoints never executed.
//!
//! Why: a clone of the expert given only the next gate cannot carry what
//! the expert's drive depends on besides the machine's state — how far
//! along its plan its carrot has moved (it moves at the expert's pace, and
//! waits while the machine lags). Where a segment begins from rest (the lift
//! after an arc, a swing that turns back) the clone's mean action sits
//! inside the valves' dead band and the machine stops for good (docs/PPO.md,
//! "The pacing guide"). Shown where the expert would have the teeth now —
//! the ghost of a racing game's time trial — the policy sees the course's
//! way and its pace, and a clone of the guide's own operator learns labels
//! that are a function of what it sees. The environment, the clone's
//! demonstrations and a live pilot run the guide the same way.

use crate::operators::{Observation, ScriptedOperator, Style};

/// The scripted expert (`smooth`'s profile) at the dial `engine_speed`
/// (rpm): the driver of the starts along the course and the pacing guide.
pub fn expert(course: &crate::sim::Course, engine_speed: f64) -> ScriptedOperator {
    ScriptedOperator::at_engine_speed(Style::Smooth, course, engine_speed)
}

/// How far the `guide_pace` action moves the guide's pace, octaves each
/// way: an action of ±1 halves or doubles it (the expert's pace at 0).
pub const GUIDE_PACE_OCTAVES: f64 = 1.0;

/// The guide: its operator and what it would do now.
#[derive(Debug, Clone)]
pub struct Ghost {
    operator: ScriptedOperator,
    action: [f64; 4],
}

impl Ghost {
    /// A guide riding along from `operator`'s state.
    pub fn new(operator: ScriptedOperator) -> Self {
        Self {
            operator,
            action: [0.0; 4],
        }
    }

    /// Let the guide's operator act on what a trainee would see now, `dt`
    /// s after its last action (its carrot moves on; its setpoints are
    /// kept, not executed).
    pub fn act(&mut self, seen: &Observation<'_>, dt: f64) {
        self.action = self.operator.act(seen, dt).as_array();
    }

    /// Let the guide move on at `2^a` times the expert's pace (`a` in
    /// [−1, 1], clamped; not finite: the expert's own): the pace a policy
    /// with the `guide_pace` action sets ([`GUIDE_PACE_OCTAVES`]).
    pub fn set_pace(&mut self, a: f64) {
        let a = if a.is_finite() {
            a.clamp(-1.0, 1.0)
        } else {
            0.0
        };
        self.operator
            .set_pace_factor((GUIDE_PACE_OCTAVES * a).exp2());
    }

    /// Where the guide would have the teeth now, world, m; `tip` (the
    /// teeth, world, m) until it has taken the sticks.
    pub fn position(&self, tip: [f64; 3]) -> [f64; 3] {
        self.operator.carrot().unwrap_or(tip)
    }

    /// The setpoints of the guide's last action, clipped to [−1, 1]: what
    /// the expert would do in the current state (a clone's label).
    pub fn action(&self) -> [f64; 4] {
        self.action.map(|v| v.clamp(-1.0, 1.0))
    }
}

#[cfg(test)]
mod tests {
    use crate::operators::{Observation, ScriptedOperator, Style};
    use crate::ppo::env::Env;
    use crate::ppo::excavator::{ExcavatorConfig, ExcavatorEnv, GoalRule, ObsKind};

    fn env(start_along: f64, max_steps: usize) -> ExcavatorEnv {
        let config = ExcavatorConfig {
            goal_rule: GoalRule::Gates,
            observation: ObsKind::Ghost,
            engine_speed: 1_133.0,
            start_along,
            max_steps,
            ..ExcavatorConfig::default()
        };
        ExcavatorEnv::new(config, None).expect("environment")
    }

    fn guide_offset(obs: &[f64]) -> [f64; 3] {
        [obs[22], obs[23], obs[24]]
    }

    #[test]
    fn driving_the_guides_labels_is_the_expert_operators_drive_bit_for_bit() {
        // What a clone of the guide learns is `smooth`'s own drive: the
        // labels, executed, move the machine exactly as the operator does.
        let (mut guided, mut driven) = (env(0.0, 400), env(0.0, 400));
        let mut obs = guided.reset(0).expect("reset");
        driven.reset(0).expect("reset");
        let mut operator = ScriptedOperator::new(Style::Smooth, driven.sim().course());
        let period = driven.action_period();
        let mut lead = 0.0f64;
        for step in 0..400 {
            assert_eq!(obs.len(), 25);
            let label = guided.ghost_action().expect("a guide");
            let own = operator
                .act(&Observation::of(driven.sim()), period)
                .as_array()
                .map(|v| v.clamp(-1.0, 1.0));
            assert_eq!(label, own, "step {step}");
            let g = guide_offset(&obs);
            let d = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
            assert!(d < 1.6, "step {step}: the guide {d} m off the teeth");
            lead = lead.max(d);
            let t = guided.step(&label).expect("step");
            driven.step(&own).expect("step");
            assert_eq!(guided.sim().output().tip, driven.sim().output().tip);
            obs = t.obs;
        }
        assert!(lead > 0.01, "the guide moved ahead of the teeth ({lead} m)");
        assert!(guided.sim().next_gate() >= 1, "it passed a gate in 40 s");
    }

    #[test]
    fn before_the_guide_takes_the_sticks_it_shows_the_teeth() {
        let mut e = env(0.0, 10);
        let obs = e.reset(0).expect("reset");
        // The expert hesitates after the engine is up: no carrot yet.
        assert_eq!(guide_offset(&obs), [0.0; 3]);
        assert_eq!(e.ghost_action(), Some([0.0; 4]));
        // Other observations carry no guide.
        let mut goal = ExcavatorEnv::new(
            ExcavatorConfig {
                observation: ObsKind::Goal,
                ..e.config().clone()
            },
            None,
        )
        .expect("environment");
        assert_eq!(goal.reset(0).expect("reset").len(), 22);
        assert_eq!(goal.ghost_action(), None);
    }

    #[test]
    fn from_a_start_along_the_course_the_guide_drives_on_not_back_to_the_first_arc() {
        // The guide of a start is the expert who drove there (a fresh
        // operator would plan the course from its first arc).
        let mut e = env(1.0, 600);
        let seed = (0..32)
            .find(|&s| {
                e.reset(s).expect("reset");
                let g = e.sim().next_gate();
                g > 2 && g + 2 < e.sim().course().gates.len()
            })
            .expect("a start in the middle of the course");
        e.reset(seed).expect("reset");
        let from = e.sim().next_gate();
        for _ in 0..600 {
            let label = e.ghost_action().expect("a guide");
            let t = e.step(&label).expect("step");
            if t.terminated || t.truncated {
                break;
            }
        }
        let m = &e.sim().output().metrics;
        assert!(
            e.sim().next_gate() > from,
            "from gate {from} to {}",
            e.sim().next_gate()
        );
        assert_eq!(m.arc_restarts, 0.0);
    }

    fn paced(guide_pace: bool, max_steps: usize) -> ExcavatorEnv {
        ExcavatorEnv::new(
            ExcavatorConfig {
                guide_pace,
                ..env(0.0, max_steps).config().clone()
            },
            None,
        )
        .expect("environment")
    }

    /// Gates the guide's own labels pass in `steps` actions with the pace
    /// action held at `pace` (the observations too, for comparison).
    fn drive_at(pace: f64, steps: usize) -> (usize, Vec<Vec<f64>>) {
        let mut e = paced(true, steps);
        let mut seen = vec![e.reset(0).expect("reset")];
        for _ in 0..steps {
            let mut label = e.ghost_label().expect("a guide");
            assert_eq!(label.len(), 5);
            assert_eq!(label[4], 0.0, "the clone's label is the expert's pace");
            label[4] = pace;
            let t = e.step(&label).expect("step");
            seen.push(t.obs);
            if t.terminated || t.truncated {
                break;
            }
        }
        (e.sim().next_gate(), seen)
    }

    #[test]
    fn the_guide_pace_action_at_zero_is_the_experts_pace_bit_for_bit() {
        // A fifth action of 0 drives exactly as the four-action
        // environment, so a clone's label (0) keeps the expert's drive.
        let mut plain = env(0.0, 300);
        assert_eq!(plain.act_dim(), 4);
        assert_eq!(paced(true, 1).act_dim(), 5);
        let mut obs = plain.reset(0).expect("reset");
        let (_, paced_seen) = drive_at(0.0, 300);
        for (step, paced_obs) in paced_seen.iter().enumerate() {
            assert_eq!(&obs, paced_obs, "step {step}");
            let label = plain.ghost_action().expect("a guide");
            match plain.step(&label) {
                Ok(t) => obs = t.obs,
                Err(e) => panic!("{e}"),
            }
        }
    }

    #[test]
    fn the_guide_pace_action_drives_the_course_faster_or_slower() {
        // The same hands following a guide at twice or half the expert's
        // pace: more gates or fewer in the same 70 s.
        let steps = 700;
        let (slow, _) = drive_at(-1.0, steps);
        let (own, _) = drive_at(0.0, steps);
        let (fast, _) = drive_at(1.0, steps);
        assert!(fast > own && own > slow, "gates {slow} < {own} < {fast}");
    }

    #[test]
    fn the_guide_pace_needs_the_guide_and_is_left_out_of_a_policy_file_when_off() {
        let goal = ExcavatorConfig {
            guide_pace: true,
            observation: ObsKind::Goal,
            ..ExcavatorConfig::default()
        };
        assert!(goal.validate().is_err());
        let json = serde_json::to_string(&ExcavatorConfig::default()).expect("json");
        assert!(!json.contains("guide_pace"), "{json}");
        let on = paced(true, 1).config().clone();
        let back: ExcavatorConfig =
            serde_json::from_str(&serde_json::to_string(&on).expect("json")).expect("parse");
        assert!(back.guide_pace);
    }
}
