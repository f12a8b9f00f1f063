//! The session's rules, without a thread: each test ticks a [`Session`] by
//! hand and reads its outputs.

use super::*;
use crate::operators::{ScriptedOperator, Style};
use crate::sim::course::CourseParams;
use crate::sim::SimConfig;

const CADENCE: Cadence = Cadence {
    state_every: 2,
    score_every: 6,
    quiet_steps: 30,
};

fn session_with(config: SimConfig, cadence: Cadence) -> Session {
    Session::new(
        "test".into(),
        Sim::new(config, 3).expect("sim"),
        None,
        cadence,
    )
}

/// The default machine with its engine started before the session: these
/// tests are about the session's input and output, not the key-on.
fn running_engine() -> SimConfig {
    let mut c = SimConfig::default();
    c.engine.start_delay = 0.0;
    c
}

fn session() -> Session {
    session_with(running_engine(), CADENCE)
}

/// The input slot as a client that sent `setpoints` long ago left it.
fn held(setpoints: Setpoints) -> TickInput<'static> {
    TickInput::Read {
        setpoints,
        fresh: None,
        controls: &[],
    }
}

fn controls(controls: &[Control]) -> TickInput<'_> {
    TickInput::Read {
        setpoints: Setpoints::default(),
        fresh: None,
        controls,
    }
}

/// Tick once; the outputs of that tick.
fn tick(s: &mut Session, input: TickInput<'_>) -> Vec<Output> {
    let mut out = Vec::new();
    let handover = s.tick(input, &mut out);
    assert_eq!(handover, None, "no restart here");
    out
}

fn step(s: &Session) -> u64 {
    s.sim().output().step
}

fn the_ending(out: &[Output]) -> &Ending {
    match out.last() {
        Some(Output::Ended(e)) => e,
        other => panic!("expected the end last, got {other:?}"),
    }
}

const PUSH: Setpoints = Setpoints {
    swing: 1.0,
    boom: 1.0,
    stick: -1.0,
    bucket: 0.5,
    engine_speed: None,
};

#[test]
fn frames_come_every_state_every_and_scores_every_score_every_step() {
    for cadence in [
        CADENCE,
        Cadence {
            state_every: 3,
            score_every: 4,
            quiet_steps: 30,
        },
    ] {
        let mut s = session_with(running_engine(), cadence);
        let (mut states, mut scores) = (Vec::new(), Vec::new());
        for _ in 0..12 {
            for o in tick(&mut s, held(Setpoints::default())) {
                match o {
                    Output::State(f) => states.push(f.step),
                    Output::Score(f) => scores.push(f.step),
                    Output::Event { .. } => {}
                    Output::Ended(e) => panic!("ended early: {e:?}"),
                }
            }
        }
        let every = |n: u64| (1..=12).filter(|k| k % n == 0).collect::<Vec<u64>>();
        assert_eq!(states, every(cadence.state_every), "{cadence:?}");
        assert_eq!(scores, every(cadence.score_every), "{cadence:?}");
    }
}

#[test]
fn a_score_frame_carries_the_change_since_the_previous_one() {
    let mut s = session();
    let mut last = 0.0;
    for _ in 0..18 {
        for o in tick(&mut s, held(PUSH)) {
            if let Output::Score(f) = o {
                assert_eq!(f.delta, f.rubric - last);
                assert_eq!(f.rubric, f.metrics.score);
                assert!(f.learned.is_none(), "rubric-only");
                last = f.rubric;
            }
        }
    }
}

#[test]
fn pause_freezes_the_session_and_resume_continues_it() {
    let mut s = session();
    tick(&mut s, held(PUSH));
    assert_eq!(step(&s), 1);
    assert!(tick(&mut s, controls(&[Control::Pause])).is_empty());
    for _ in 0..5 {
        assert!(tick(&mut s, held(PUSH)).is_empty(), "paused: no output");
    }
    assert_eq!(step(&s), 1, "no step while paused");
    tick(&mut s, controls(&[Control::Resume]));
    assert_eq!(step(&s), 2);
    // Paused and resumed within one tick: it steps.
    tick(&mut s, controls(&[Control::Pause, Control::Resume]));
    assert_eq!(step(&s), 3);
    assert!(s.is_live());
}

/// Step a fresh simulator of the default course with `first` for `n`
/// steps, then with zero setpoints up to `total`: its joints.
fn reference(first: Setpoints, n: u64, total: u64) -> [crate::sim::JointState; 4] {
    let mut sim = Sim::new(running_engine(), 3).expect("sim");
    for k in 0..total {
        sim.step(&if k < n { first } else { Setpoints::default() });
    }
    sim.output().joints
}

#[test]
fn a_quiet_client_keeps_its_setpoints_for_quiet_steps_then_gets_zero() {
    let cadence = Cadence {
        quiet_steps: 10,
        ..CADENCE
    };
    let mut s = session_with(running_engine(), cadence);
    let out = tick(
        &mut s,
        TickInput::Read {
            setpoints: PUSH,
            fresh: Some(7),
            controls: &[],
        },
    );
    let mut seqs: Vec<u64> = Vec::new();
    seqs.extend(out.iter().filter_map(|o| match o {
        Output::State(f) => Some(f.seq),
        _ => None,
    }));
    for _ in 1..40 {
        for o in tick(&mut s, held(PUSH)) {
            if let Output::State(f) = o {
                seqs.push(f.seq);
            }
        }
    }
    assert!(
        seqs.iter().all(|q| *q == 7),
        "the frames carry the seq applied"
    );
    // The fresh read counts as the first of the ten: ten steps with the
    // setpoints, then zero.
    let joints = s.sim().output().joints;
    assert_eq!(joints, reference(PUSH, 10, 40));
    assert_ne!(joints, reference(PUSH, 11, 40), "not one step later");
    assert_ne!(joints, reference(PUSH, 40, 40), "zero made a difference");
}

#[test]
fn a_busy_input_slot_keeps_the_setpoints_and_is_no_sign_of_a_quiet_client() {
    let cadence = Cadence {
        quiet_steps: 5,
        ..CADENCE
    };
    let mut s = session_with(running_engine(), cadence);
    tick(
        &mut s,
        TickInput::Read {
            setpoints: PUSH,
            fresh: Some(1),
            controls: &[],
        },
    );
    for _ in 0..20 {
        tick(&mut s, TickInput::Busy);
    }
    for _ in 0..9 {
        tick(&mut s, held(PUSH));
    }
    // One fresh tick, 20 busy ones, four quiet ones; then zero.
    assert_eq!(step(&s), 30);
    assert_eq!(s.sim().output().joints, reference(PUSH, 25, 30));
}

#[test]
fn end_ends_the_session_as_ended_and_then_nothing_happens() {
    let mut s = session();
    for _ in 0..3 {
        tick(&mut s, held(PUSH));
    }
    let out = tick(&mut s, controls(&[Control::End, Control::Pause]));
    assert_eq!(out.len(), 1, "only the end: {out:?}");
    let e = the_ending(&out);
    assert_eq!(e.status, SessionStatus::Ended);
    assert!(!e.restart && !e.expert);
    assert_eq!(e.steps, 3, "the end step is not taken");
    assert_eq!(s.status(), SessionStatus::Ended);
    assert!(
        tick(&mut s, held(PUSH)).is_empty(),
        "an ended session is still"
    );
    let mut again = Vec::new();
    s.end(SessionStatus::Interrupted, &mut again);
    assert!(again.is_empty(), "ending twice ends once");
    assert_eq!(s.status(), SessionStatus::Ended);
}

#[test]
fn a_detach_ends_the_session_as_interrupted() {
    let mut s = session();
    let out = tick(&mut s, controls(&[Control::Detach]));
    assert_eq!(the_ending(&out).status, SessionStatus::Interrupted);
    assert!(!s.is_live() && !s.restarting());
}

#[test]
fn the_driver_may_end_a_session_with_its_own_status() {
    let mut s = session();
    tick(&mut s, held(PUSH));
    let mut out = Vec::new();
    s.end(SessionStatus::Interrupted, &mut out);
    let e = the_ending(&out);
    assert_eq!((e.status, e.steps), (SessionStatus::Interrupted, 1));
    assert_eq!(e.metrics, s.sim().output().metrics);
}

#[test]
fn a_restart_ends_the_attempt_and_hands_the_controls_after_it_on() {
    let mut s = session();
    tick(&mut s, held(PUSH));
    let mut out = Vec::new();
    let cs = [Control::Restart, Control::Pause, Control::Restart];
    let handover = s.tick(controls(&cs), &mut out);
    assert_eq!(
        handover,
        Some(Handover(1)),
        "the successor pauses, restarts"
    );
    let e = the_ending(&out);
    assert_eq!(e.status, SessionStatus::Ended);
    assert!(e.restart, "the summary says a successor follows");
    assert!(s.restarting() && !s.is_live());
    assert_eq!(out.len(), 1);
}

#[test]
fn a_burst_of_restarts_is_one_restart() {
    let mut s = session();
    let mut out = Vec::new();
    let cs = [
        Control::Pause,
        Control::Restart,
        Control::Restart,
        Control::Restart,
        Control::End,
        Control::Restart,
    ];
    let handover = s.tick(controls(&cs), &mut out);
    assert_eq!(
        handover,
        Some(Handover(4)),
        "the successor gets End, Restart"
    );
    assert_eq!(out.len(), 1, "one attempt ended: {out:?}");
    assert!(the_ending(&out).restart);
    // Nothing is left over after a lone restart.
    let mut s = session();
    let mut out = Vec::new();
    let handover = s.tick(controls(&[Control::Restart]), &mut out);
    assert_eq!(
        handover,
        Some(Handover(1)),
        "past the end: nothing to hand on"
    );
}

#[test]
fn time_up_ends_as_time_up_with_a_last_score_and_no_expert() {
    let config = SimConfig {
        max_exercise_time: 0.55,
        ..running_engine()
    };
    let mut s = session_with(config, CADENCE);
    let mut last = Vec::new();
    for _ in 0..100 {
        last = tick(&mut s, held(PUSH));
        if !s.is_live() {
            break;
        }
    }
    assert_eq!(s.status(), SessionStatus::TimeUp);
    let e = the_ending(&last);
    assert_eq!(
        (e.status, e.steps, e.expert, e.restart),
        (SessionStatus::TimeUp, 33, false, false)
    );
    // The last step is scored although 33 is no multiple of 6.
    assert!(last
        .iter()
        .any(|o| matches!(o, Output::Score(f) if f.step == 33)));
    assert!(last.iter().any(|o| matches!(
        o,
        Output::Event {
            event: SimEvent::Ended {
                reason: EndReason::TimeUp
            },
            ..
        }
    )));
}

#[test]
fn a_completed_course_ends_as_completed_and_an_expert_run_is_expert() {
    let d = running_engine();
    // One gate straight ahead, the machine swung away from it: a short
    // run that still has to swing through the gate.
    let config = SimConfig {
        initial_joints: [
            -1.2,
            d.initial_joints[1],
            d.initial_joints[2],
            d.initial_joints[3],
        ],
        course: CourseParams {
            gates: 1,
            arcs: 1,
            arc_sizes: Vec::new(),
            heading: 0.0,
            jitter: [0.0, 0.0],
            ..CourseParams::front_sweep()
        },
        ..d
    };
    let mut s = session_with(config, CADENCE);
    let mut op = ScriptedOperator::new(Style::Smooth, s.sim().course());
    let mut last = Vec::new();
    for seq in 1..=60_000 {
        let setpoints = op.act_in(s.sim());
        let input = TickInput::Read {
            setpoints,
            fresh: Some(seq),
            controls: &[],
        };
        last.clear();
        assert_eq!(s.tick(input, &mut last), None);
        if !s.is_live() {
            break;
        }
    }
    let e = the_ending(&last);
    assert_eq!(e.status, SessionStatus::Completed);
    assert!(e.expert, "a smooth run of one gate: {e:?}");
    assert_eq!(e.steps, step(&s));
    assert!(e.steps > 300, "it swung to the gate: {} steps", e.steps);
}

#[test]
fn a_piloted_session_ignores_the_client_sticks_obeys_pause_and_ends_itself() {
    let policy = super::super::autopilot::test_policy(4, [0.6, 0.0, 0.0, 0.0]);
    let sim = Sim::new(SimConfig::default(), 3).expect("sim");
    let pilot = Autopilot::new(&policy, sim.course().clone(), sim.config().dt).expect("a pilot");
    let mut s = Session::new("test".into(), sim, None, CADENCE).with_pilot(pilot);
    assert_eq!(s.pilot_name(), Some("p"));
    // The client pushes the swing right the whole time; the policy swings left.
    let right = Setpoints {
        swing: -1.0,
        ..PUSH
    };
    let swing0 = s.sim().output().joints[0].angle;
    let mut last = Vec::new();
    let mut paused_at = None;
    for k in 0..60 * 30 {
        if s.sim().output().time > 3.0 && paused_at.is_none() {
            assert!(tick(&mut s, controls(&[Control::Pause])).is_empty());
            paused_at = Some(step(&s));
            assert!(tick(&mut s, held(right)).is_empty(), "paused: no step");
            assert_eq!(paused_at, Some(step(&s)));
            tick(&mut s, controls(&[Control::Resume]));
        }
        let input = TickInput::Read {
            setpoints: right,
            fresh: Some(k),
            controls: &[],
        };
        last.clear();
        assert_eq!(s.tick(input, &mut last), None);
        let applied = last
            .iter()
            .any(|o| matches!(o, Output::State(f) if f.seq != 0));
        assert!(!applied, "no client setpoints applied");
        if !s.is_live() {
            break;
        }
    }
    assert!(paused_at.is_some(), "the engine started after 3 s");
    let e = the_ending(&last);
    assert_eq!(e.status, SessionStatus::Ended, "as an `end` ends it");
    assert!(!e.restart);
    let swing = s.sim().output().joints[0].angle;
    assert!(swing > swing0, "the policy's swing: {swing0} → {swing}");
    assert!(e.time < 10.0, "well before time is up: {} s", e.time);
}
