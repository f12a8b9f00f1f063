//! The engine under hydraulic load, through the whole simulator.

use crate::common::{drive_to, metric};
use excaval::{Setpoints, Sim, SimConfig};

#[test]
fn zero_command_gives_idle_values() {
    let mut sim = Sim::new(SimConfig::default(), 1).expect("sim");
    for _ in 0..(20 * 60) {
        sim.step(&Setpoints::default());
    }
    let spec = &sim.config().engine;
    let m = &sim.output().metrics;
    // Idle brake power is the accessories plus the pump's stand-by flow.
    let hyd = &sim.config().hydraulics;
    let standby =
        spec.accessory_power + hyd.standby_pressure * hyd.standby_flow / hyd.pump_efficiency;
    // (Within 3 %: a holding servo's creep leaks a little flow.)
    assert!(
        (m.current_engine_power - standby).abs() < 0.03 * standby,
        "power {} vs {standby}",
        m.current_engine_power
    );
    assert!(m.current_engine_power < 0.08 * spec.rated_power);
    assert!(
        m.engine_torque < 0.22 * spec.peak_torque,
        "torque {}",
        m.engine_torque
    );
    assert!(
        m.engine_rpm > spec.high_idle_rpm - 80.0,
        "rpm {}",
        m.engine_rpm
    );
    assert!(m.engine_average_power < 8.0);
    // Idling for 20 s is one idle episode covering the whole session.
    assert_eq!(m.idle_count, 1.0);
    assert!((m.idle_time - 20.0).abs() < 0.05);
    assert!(m.operating_ratio < 0.5);
}

#[test]
fn full_command_on_all_four_gives_near_rated_power_and_rising_fuel() {
    let mut sim = Sim::new(SimConfig::default(), 1).expect("sim");
    // Face away from the course, arm low and extended so every function has travel.
    drive_to(
        &mut sim,
        &[std::f64::consts::PI, -0.3, -1.2, -1.0],
        1.0,
        8.0,
    );
    let spec = sim.config().engine.clone();
    let fuel_before = metric(&sim, "Fuel Consumption");
    let mut peak_power: f64 = 0.0;
    let mut peak_torque: f64 = 0.0;
    let mut fuel = vec![fuel_before];
    for _ in 0..90 {
        let m = &sim.step(&Setpoints::new([1.0, 1.0, 1.0, 1.0])).metrics;
        peak_power = peak_power.max(m.current_engine_power);
        peak_torque = peak_torque.max(m.engine_torque);
        fuel.push(m.fuel_consumption);
    }
    assert!(
        peak_power > 0.8 * spec.rated_power,
        "peak power {peak_power}"
    );
    assert!(
        peak_torque > 0.7 * spec.peak_torque,
        "peak torque {peak_torque}"
    );
    assert!(
        fuel.windows(2).all(|w| w[1] > w[0]),
        "fuel consumption must rise every step"
    );
    // Loaded, the governor droops.
    assert!(metric(&sim, "Engine RPM (%)") < spec.high_idle_rpm - 100.0);
}

#[test]
fn running_averages_equal_the_mean_of_the_instantaneous_samples() {
    let mut sim = Sim::new(SimConfig::default(), 1).expect("sim");
    let spec = sim.config().engine.clone();
    let (mut p, mut t, mut n) = (0.0, 0.0, 0.0);
    for k in 0..1_200 {
        let s = ((k as f64) / 90.0).sin();
        let m = &sim
            .step(&Setpoints::new([0.3 * s, 0.8 * s, -0.6 * s, 0.5]))
            .metrics;
        p += 100.0 * m.current_engine_power / spec.rated_power;
        t += 100.0 * m.engine_torque / spec.peak_torque;
        n += 1.0;
    }
    let m = &sim.output().metrics;
    assert!(
        (m.engine_average_power - p / n).abs() < 1e-9,
        "{} vs {}",
        m.engine_average_power,
        p / n
    );
    assert!((m.engine_torque_average - t / n).abs() < 1e-9);
    assert!(m.engine_average_power > 3.0, "the script loaded the engine");
}
