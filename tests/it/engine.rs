//! The engine under hydraulic load, through the whole simulator: the
//! key-on start, the dial, power = torque × ω, no-load torque, and what a
//! lower setting costs and saves.

use crate::common::{drive_to, hold, metric};
use excaval::{Setpoints, Sim, SimConfig};

const OMEGA_PER_RPM: f64 = std::f64::consts::TAU / 60.0;

/// Steps to the end of the key-on delay and the run-up (4 s past it).
fn start(sim: &mut Sim) {
    let t = sim.config().engine.start_delay + 4.0;
    hold(sim, Setpoints::default(), t);
}

#[test]
fn the_engine_is_off_and_nothing_moves_until_the_key_on_time() {
    let mut sim = Sim::new(SimConfig::default(), 1).expect("sim");
    let mut still = sim.clone();
    let off = (sim.config().engine.start_delay / sim.config().dt) as usize - 1;
    for _ in 0..off {
        let m = &sim.step(&Setpoints::new([1.0, 1.0, 1.0, 1.0])).metrics;
        assert_eq!(m.engine_rpm, 0.0);
        assert_eq!(m.current_engine_power, 0.0);
        assert_eq!(m.engine_average_power, 0.0, "averages start at the key-on");
        assert_eq!(m.fuel_consumption, 0.0);
        still.step(&Setpoints::default());
    }
    // No pump flow: full sticks move the machine exactly as none do.
    assert_eq!(sim.output().joints, still.output().joints);
}

/// Vortex's `Fuel Consumption Rate Average` is no mean of percentages: on
/// every sample of the real sessions it is 3,600 × `Fuel Consumption` /
/// `Exercise Time`, the litres burnt per hour of the whole session, the
/// engine-off seconds included (which is why the real averages climb over
/// the first minutes while the power average does not).
#[test]
fn the_fuel_average_is_litres_per_hour_of_the_whole_session() {
    let mut sim = Sim::new(SimConfig::default(), 1).expect("sim");
    let key_on = sim.config().engine.start_delay;
    for k in 0..1_200 {
        let s = ((k as f64) / 50.0).sin();
        let out = sim.step(&Setpoints::new([0.5 * s, 0.8 * s, -0.6 * s, 0.4]));
        let m = &out.metrics;
        let expected = 3_600.0 * m.fuel_consumption / out.time;
        assert!(
            (m.fuel_rate_average - expected).abs() <= 1e-9 * expected.max(1.0),
            "step {k}: {} vs {expected}",
            m.fuel_rate_average
        );
        if out.time < key_on - 1e-9 {
            assert_eq!(m.fuel_rate_average, 0.0, "no fuel before the key-on");
        }
    }
    assert!(
        sim.output().metrics.fuel_rate_average > 1.0,
        "the engine burnt fuel"
    );
}

#[test]
fn power_is_torque_times_omega_at_every_step() {
    let mut sim = Sim::new(SimConfig::default(), 1).expect("sim");
    for k in 0..1_500 {
        let s = ((k as f64) / 70.0).sin();
        let m = &sim
            .step(&Setpoints::new([0.6 * s, 0.9 * s, -0.7 * s, 0.5]))
            .metrics;
        let tw = m.engine_torque * m.engine_rpm * OMEGA_PER_RPM;
        assert!(
            (m.current_engine_power - tw).abs() <= 1e-9 * tw.max(1.0),
            "step {k}"
        );
    }
}

#[test]
fn the_idle_engine_reads_the_no_load_torque_at_every_dial_setting() {
    let spec = SimConfig::default().engine;
    for &setting in &spec.speed_settings {
        let mut sim = Sim::new(SimConfig::default(), 1).expect("sim");
        sim.step(&Setpoints::default().with_engine_speed(setting));
        start(&mut sim);
        hold(&mut sim, Setpoints::default(), 14.0);
        let m = &sim.output().metrics;
        assert_eq!(m.engine_speed_setting, setting);
        assert!(
            (m.engine_rpm - setting).abs() < 0.01 * setting,
            "{setting}: {}",
            m.engine_rpm
        );
        // The real sessions' floor: 195 N·m at every setting.
        assert!(
            (193.0..200.0).contains(&m.engine_torque),
            "{setting}: {}",
            m.engine_torque
        );
        // Idling is counted from the key-on, never while the engine is off,
        // and only past Vortex's threshold.
        let past =
            m.exercise_time - spec.start_delay - excaval::sim::metrics::IdleTracker::THRESHOLD;
        assert_eq!(m.idle_count, 1.0);
        assert!(
            (m.idle_time - past).abs() < 0.05,
            "{} vs {past}",
            m.idle_time
        );
    }
}

#[test]
fn a_lower_setting_makes_the_functions_slower_and_burns_less_fuel() {
    let run = |setting: f64| {
        let mut sim = Sim::new(SimConfig::default(), 1).expect("sim");
        sim.step(&Setpoints::default().with_engine_speed(setting));
        start(&mut sim);
        let swing0 = sim.output().joints[0].angle;
        let fuel0 = metric(&sim, "Fuel Consumption");
        // Face away from the course: a full swing for 3 s.
        hold(&mut sim, Setpoints::new([1.0, 0.0, 0.0, 0.0]), 3.0);
        let m = &sim.output().metrics;
        (
            sim.output().joints[0].angle - swing0,
            m.fuel_consumption - fuel0,
        )
    };
    let (slow_swing, slow_fuel) = run(1133.0);
    let (fast_swing, fast_fuel) = run(1800.0);
    assert!(
        slow_swing < 0.8 * fast_swing,
        "swing {slow_swing} vs {fast_swing} rad"
    );
    assert!(
        slow_fuel < 0.8 * fast_fuel,
        "fuel {slow_fuel} vs {fast_fuel}"
    );
}

#[test]
fn full_command_on_all_four_loads_the_engine_to_the_pumps_limiter() {
    let mut sim = Sim::new(SimConfig::default(), 1).expect("sim");
    start(&mut sim);
    drive_to(
        &mut sim,
        &[std::f64::consts::PI, -0.3, -1.2, -1.0],
        1.0,
        8.0,
    );
    let spec = sim.config().engine.clone();
    let mut peak_torque: f64 = 0.0;
    let mut fuel = vec![metric(&sim, "Fuel Consumption")];
    for _ in 0..90 {
        let m = &sim.step(&Setpoints::new([1.0, 1.0, 1.0, 1.0])).metrics;
        peak_torque = peak_torque.max(m.engine_torque);
        fuel.push(m.fuel_consumption);
        // The anti-stall control keeps the engine on its setting.
        assert!(
            m.engine_rpm > 0.9 * spec.default_setting,
            "rpm {}",
            m.engine_rpm
        );
    }
    // The pump's regulator, not the engine, is the ceiling: its torque
    // limit (about 250 N·m on top of the no-load torque, as the real
    // sessions' working peaks) is reached, and the engine keeps headroom.
    let hyd = &sim.config().hydraulics;
    let omega = spec.default_setting * std::f64::consts::TAU / 60.0;
    let limiter = spec.no_load_torque + hyd.torque_limited_power(1.0) / omega;
    assert!(
        peak_torque > 0.95 * limiter && peak_torque < spec.peak_torque,
        "peak torque {peak_torque} vs the limiter's {limiter}"
    );
    assert!(
        fuel.windows(2).all(|w| w[1] > w[0]),
        "fuel rises every step"
    );
}

#[test]
fn the_averages_start_high_at_the_key_on_and_settle() {
    let mut sim = Sim::new(SimConfig::default(), 1).expect("sim");
    start(&mut sim);
    let early = metric(&sim, "Engine Torque Average");
    hold(&mut sim, Setpoints::default(), 60.0);
    let settled = metric(&sim, "Engine Torque Average");
    assert!(early > settled + 10.0, "{early} → {settled}");
}

#[test]
fn running_averages_are_means_over_the_running_steps() {
    let mut sim = Sim::new(SimConfig::default(), 1).expect("sim");
    let spec = sim.config().engine.clone();
    let (mut p, mut t, mut n) = (0.0, 0.0, 0.0);
    for k in 0..1_200 {
        let s = ((k as f64) / 90.0).sin();
        let m = &sim
            .step(&Setpoints::new([0.3 * s, 0.8 * s, -0.6 * s, 0.5]))
            .metrics;
        if m.engine_rpm > 0.0 {
            p += 100.0 * m.current_engine_power / spec.power_reference;
            t += 100.0 * m.engine_torque / spec.peak_torque;
            n += 1.0;
        }
    }
    let m = &sim.output().metrics;
    assert!(
        (m.engine_average_power - p / n).abs() < 1e-9,
        "{} vs {}",
        m.engine_average_power,
        p / n
    );
    assert!((m.engine_torque_average - t / n).abs() < 1e-9);
}

#[test]
fn the_dial_is_latched_and_a_non_finite_setting_is_rejected() {
    let mut sim = Sim::new(SimConfig::default(), 1).expect("sim");
    sim.step(&Setpoints::default().with_engine_speed(1300.0));
    assert_eq!(
        metric(&sim, "Engine speed setting"),
        1356.0,
        "snapped to its detent"
    );
    hold(&mut sim, Setpoints::default(), 1.0);
    assert_eq!(
        metric(&sim, "Engine speed setting"),
        1356.0,
        "stays without a new value"
    );
    sim.step(&Setpoints::default().with_engine_speed(f64::NAN));
    assert_eq!(metric(&sim, "Engine speed setting"), 1356.0);
    assert_eq!(metric(&sim, "Setpoints rejected"), 1.0);
}
