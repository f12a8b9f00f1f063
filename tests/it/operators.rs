//! The scripted reference operators on the default course.

use excaval::operators::headless;
use excaval::operators::Style;
use excaval::SimConfig;

use crate::common::COUNTERS;

fn in_expert_ranges(m: &excaval::sim::Metrics) -> bool {
    (24.0..=34.0).contains(&m.engine_torque_average)
        && (10.0..=20.0).contains(&m.engine_average_power)
        && (3.0..=5.0).contains(&m.fuel_rate_average)
}

#[test]
fn smooth_completes_the_default_course_with_no_infraction_in_the_expert_ranges() {
    for seed in [1, 2, 3] {
        let s = headless::run(SimConfig::default(), Style::Smooth, seed).expect("session");
        let m = &s.summary;
        assert_eq!(m.goals_met, 11.0, "seed {seed}");
        for name in COUNTERS {
            assert_eq!(m.get(name), Some(0.0), "seed {seed}: {name}");
        }
        assert!(
            in_expert_ranges(m),
            "seed {seed}: power {} torque {} fuel {}",
            m.engine_average_power,
            m.engine_torque_average,
            m.fuel_rate_average
        );
        assert_eq!(s.score, 0.0);
        assert!(s.expert);
    }
}

#[test]
fn aggressive_lands_clearly_above_the_expert_engine_ranges() {
    let s = headless::run(SimConfig::default(), Style::Aggressive, 1).expect("session");
    let m = &s.summary;
    assert!(!in_expert_ranges(m));
    assert!(
        m.engine_torque_average > 40.0,
        "torque {}",
        m.engine_torque_average
    );
    assert!(
        m.engine_average_power > 25.0,
        "power {}",
        m.engine_average_power
    );
    assert!(m.fuel_rate_average > 5.5, "fuel {}", m.fuel_rate_average);
}

/// Guards Vortex's path-timer bookkeeping (docs/SIMULATOR.md, "Made in
/// session 26"): `Total time out of path` moves only when a goal is met,
/// and `Average time out of path range` is it over the completed paths.
#[test]
fn the_time_out_of_path_is_totalled_at_goals_and_averaged_over_completed_paths() {
    let mut sim = excaval::Sim::new(SimConfig::default(), 1).expect("sim");
    let mut op = excaval::operators::ScriptedOperator::new(Style::Aggressive, sim.course());
    let (mut goals, mut total, mut moves) = (sim.output().metrics.goals_met, 0.0, 0);
    loop {
        let sp = op.act_in(&sim);
        let o = sim.step(&sp);
        let m = &o.metrics;
        if m.total_time_out != total {
            assert!(
                m.goals_met > goals,
                "the total moved at {} s without a goal",
                m.exercise_time
            );
            moves += 1;
        }
        let completed = m.goals_met - 1.0;
        let expected = if completed > 0.0 {
            m.total_time_out / completed
        } else {
            0.0
        };
        assert!(
            (m.average_time_out - expected).abs() < 1e-9,
            "at {} s: {} vs {expected}",
            m.exercise_time,
            m.average_time_out
        );
        (goals, total) = (m.goals_met, m.total_time_out);
        if o.done {
            break;
        }
    }
    assert!(
        moves > 0,
        "the aggressive operator leaves the range somewhere"
    );
}

#[test]
fn per_step_score_deltas_sum_to_the_final_score() {
    let mut sim = excaval::Sim::new(SimConfig::default(), 1).expect("sim");
    let mut op = excaval::operators::ScriptedOperator::new(Style::Aggressive, sim.course());
    let mut sum = 0.0;
    loop {
        let sp = op.act_in(&sim);
        let o = sim.step(&sp);
        sum += o.metrics.score_delta;
        if o.done {
            break;
        }
    }
    assert_eq!(sum, sim.output().metrics.score);
}

#[test]
fn an_operator_turns_the_dial_and_waits_for_the_engine_before_touching_the_sticks() {
    let mut sim = excaval::Sim::new(SimConfig::default(), 1).expect("sim");
    let mut op = excaval::operators::ScriptedOperator::new(Style::Smooth, sim.course());
    let dial = Style::Smooth.profile().engine_speed;
    let mut waited = 0;
    for _ in 0..(10 * 60) {
        let ready = sim.output().metrics.engine_rpm >= excaval::operators::ENGINE_READY * dial;
        let sp = op.act_in(&sim);
        assert_eq!(
            sp.engine_speed,
            Some(dial),
            "the dial at the operator's habit"
        );
        if !ready {
            assert_eq!(
                sp.as_array(),
                [0.0; 4],
                "hands off until the engine has run up"
            );
            waited += 1;
        }
        sim.step(&sp);
    }
    let key_on = (SimConfig::default().engine.start_delay * 60.0) as usize;
    assert!(waited > key_on, "waited {waited} steps");
    assert_eq!(sim.output().metrics.engine_speed_setting, dial);
}

/// Issue #13 §1 and "Pace follows the dial" (docs/SIMULATOR.md): an
/// operator's hands move the functions faster at a higher setting, as the
/// pump's flow does, so the same operator finishes sooner at 1,800 rpm
/// than at 1,133 — by about the flow ratio (1.59), less the session's
/// fixed parts (key-on, run-up, hesitation) — and still completes the
/// course without an infraction.
#[test]
fn the_same_operator_finishes_sooner_at_a_higher_dial_setting() {
    let expert = Style::Smooth.profile();
    let duration = |rpm: f64| {
        let profile = excaval::operators::SkillProfile {
            engine_speed: rpm,
            ..expert.clone()
        };
        let (s, _) =
            headless::run_profile(SimConfig::default(), "smooth", &profile, 1, 1).expect("session");
        assert_eq!(s.status, "completed", "{rpm} rpm");
        for name in COUNTERS {
            assert_eq!(s.summary.get(name), Some(0.0), "{rpm} rpm: {name}");
        }
        s.summary.exercise_time
    };
    let (economy, top) = (duration(1_133.0), duration(1_800.0));
    let ratio = economy / top;
    assert!(
        (1.3..=1.7).contains(&ratio),
        "{economy} s at 1,133 rpm vs {top} s at 1,800: ratio {ratio}"
    );
}

/// Guards the final path (docs/SIMULATOR.md, "The final path"): with
/// `course.return_to_start` the smooth operator passes every gate, lifts
/// over the poles and sets the bucket down at the finish, and only that
/// ends the session; without it the session ends on the last gate.
#[test]
fn with_the_final_path_the_smooth_operator_sets_the_bucket_down_at_the_finish() {
    let mut config = SimConfig::default();
    config.course.return_to_start = true;
    for seed in [1, 2] {
        let plain = headless::run(SimConfig::default(), Style::Smooth, seed).expect("session");
        let s = headless::run(config.clone(), Style::Smooth, seed).expect("session");
        let m = &s.summary;
        assert_eq!(s.status, "completed", "seed {seed}");
        assert_eq!(m.goals_met, 11.0, "seed {seed}");
        for name in COUNTERS {
            assert_eq!(m.get(name), Some(0.0), "seed {seed}: {name}");
        }
        assert!(
            m.bucket_height <= excaval::sim::course::SET_DOWN_HEIGHT,
            "seed {seed}: ended with the teeth at {} m",
            m.bucket_height
        );
        // The final path is one more lift: longer than nothing, shorter
        // than the course's paths together.
        let extra = m.exercise_time - plain.summary.exercise_time;
        assert!(
            (10.0..=0.5 * plain.summary.exercise_time).contains(&extra),
            "seed {seed}: {extra} s after the last gate"
        );
        // It met no goal: the completed paths' figures are the plain run's.
        assert_eq!(m.average_path_score, plain.summary.average_path_score);
        assert_eq!(m.average_path_time, plain.summary.average_path_time);
    }
}

/// Guards the course round the machine (`CourseParams::round_the_machine`,
/// docs/SIMULATOR.md "Read in session 37"): the smooth operator swings
/// clockwise right round through every gate, as the real sessions do, and
/// sets the bucket down at the finish straight ahead, a whole turn from
/// where it started, with no infraction.
#[test]
fn on_the_course_round_the_machine_the_smooth_operator_swings_a_whole_turn_back_to_its_start() {
    use excaval::operators::Observation;
    use excaval::operators::ScriptedOperator;
    use excaval::sim::Sim;
    let config = SimConfig {
        course: excaval::sim::CourseParams::round_the_machine(),
        ..SimConfig::default()
    };
    for seed in [1, 2] {
        let mut sim = Sim::new(config.clone(), seed).expect("valid");
        let mut op = ScriptedOperator::new(Style::Smooth, sim.course());
        let mut swing_max = f64::NEG_INFINITY;
        loop {
            let sp = op.act_in(&sim);
            let done = sim.step(&sp).done;
            swing_max = swing_max.max(Observation::of(&sim).joints[0].angle);
            if done {
                break;
            }
        }
        assert!(sim.exercise_complete(), "seed {seed}: completed");
        let m = &sim.output().metrics;
        assert_eq!(m.goals_met, 11.0, "seed {seed}");
        for name in COUNTERS {
            assert_eq!(m.get(name), Some(0.0), "seed {seed}: {name}");
        }
        let swing = Observation::of(&sim).joints[0].angle;
        let turn = std::f64::consts::TAU;
        assert!(
            (swing + turn).abs() < 0.3,
            "seed {seed}: ended at swing {swing} rad, not a whole turn clockwise"
        );
        assert!(
            swing_max < 0.1,
            "seed {seed}: never swung back past the start ({swing_max})"
        );
    }
}

/// Guards reach gates in a driven session (docs/SIMULATOR.md, "Reach
/// gates"): on the course round the machine with them the smooth operator
/// passes every gate clean, and each path to a reach gate is what the real
/// sessions' paths 2, 8 and 10 are: the reach changes by more than 2 m and
/// the swing by no more than the layout's half gap of arc at the gate's
/// circle (its trailing pole stands on the gate before it's radial line),
/// 0.17–0.31 rad, where a swing low path swings a sector.
#[test]
fn on_a_course_with_reach_gates_the_smooth_operator_reaches_through_them_hardly_swinging() {
    use excaval::operators::{Observation, ScriptedOperator};
    use excaval::sim::{ExerciseEvent, GateKind, Sim, SimEvent};
    let config = SimConfig {
        course: excaval::sim::CourseParams::round_with_reach_gates(),
        ..SimConfig::default()
    };
    let mut sim = Sim::new(config, 2).expect("valid");
    let mut op = ScriptedOperator::new(Style::Smooth, sim.course());
    // (swing, reach) of the teeth at every goal, the start first.
    let at = |sim: &Sim| {
        let o = Observation::of(sim);
        (o.joints[0].angle, o.tip[0].hypot(o.tip[1]))
    };
    let mut goals = vec![at(&sim)];
    loop {
        let sp = op.act_in(&sim);
        let done = sim.step(&sp).done;
        for e in &sim.output().events {
            if let SimEvent::Exercise {
                event: ExerciseEvent::GatePassed { .. },
            } = e
            {
                goals.push(at(&sim));
            }
        }
        if done {
            break;
        }
    }
    assert!(sim.exercise_complete(), "completed");
    let m = &sim.output().metrics;
    assert_eq!(m.goals_met, 11.0);
    for name in COUNTERS {
        assert_eq!(m.get(name), Some(0.0), "{name}");
    }
    let gates = &sim.course().gates;
    assert_eq!(goals.len(), gates.len() + 1, "one pass per gate");
    for (g, gate) in gates
        .iter()
        .enumerate()
        .filter(|(_, g)| g.kind != GateKind::Swing)
    {
        let ((swing0, r0), (swing1, r1)) = (goals[g], goals[g + 1]);
        let half_gap = sim.course().params.gap / 2.0 / gate.radius;
        let swung = (swing1 - swing0).abs();
        assert!(swung < half_gap + 0.05, "gate {g}: swung {swung} rad");
        let moved = (r1 - r0) * gate.kind.radial_sign();
        assert!(moved > 2.0, "gate {g}: reach changed {moved} m");
    }
}
