//! Bit-for-bit determinism, seeds, snapshots and sanitised input.

use excaval::{Setpoints, Sim, SimConfig, StepOutput};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A smooth random setpoint sequence (seeded).
fn script(seed: u64, steps: usize) -> Vec<Setpoints> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut u = [0.0f64; 4];
    (0..steps)
        .map(|_| {
            for x in &mut u {
                *x = (*x + rng.random_range(-0.08..0.08)).clamp(-1.0, 1.0);
            }
            Setpoints::new(u)
        })
        .collect()
}

/// Every float of an output, as bits.
fn bits(o: &StepOutput) -> Vec<u64> {
    let mut v: Vec<u64> = o.tip.iter().map(|x| x.to_bits()).collect();
    for j in &o.joints {
        v.extend([j.angle.to_bits(), j.speed.to_bits(), j.torque.to_bits()]);
    }
    for b in &o.bodies {
        v.extend(
            b.position
                .iter()
                .chain(&b.rotation)
                .map(|x| u64::from(x.to_bits())),
        );
    }
    v.extend(o.metrics.values().iter().map(|x| x.to_bits()));
    v
}

#[test]
fn same_seed_and_setpoints_give_bit_identical_outputs_over_10000_steps() {
    let sps = script(11, 10_000);
    let mut a = Sim::new(SimConfig::default(), 5).expect("sim");
    let mut b = Sim::new(SimConfig::default(), 5).expect("sim");
    for (k, sp) in sps.iter().enumerate() {
        let (oa, ob) = (bits(a.step(sp)), bits(b.step(sp)));
        assert_eq!(oa, ob, "outputs diverge at step {k}");
        assert_eq!(
            a.output().events,
            b.output().events,
            "events diverge at step {k}"
        );
    }
    // The script really moved the machine.
    assert!(a.output().joints.iter().any(|j| j.angle.abs() > 0.2));
}

#[test]
fn a_different_seed_gives_a_different_course() {
    let a = Sim::new(SimConfig::default(), 1).expect("sim");
    let b = Sim::new(SimConfig::default(), 2).expect("sim");
    assert_ne!(a.course().gates, b.course().gates);
    assert_eq!(a.course().gates.len(), b.course().gates.len());
}

#[test]
fn restore_continues_bit_for_bit_like_the_original() {
    let sps = script(3, 1_200);
    let mut sim = Sim::new(SimConfig::default(), 9).expect("sim");
    for sp in &sps[..600] {
        sim.step(sp);
    }
    let snap = sim.snapshot();
    let straight: Vec<Vec<u64>> = sps[600..].iter().map(|sp| bits(sim.step(sp))).collect();
    sim.restore(&snap);
    let again: Vec<Vec<u64>> = sps[600..].iter().map(|sp| bits(sim.step(sp))).collect();
    assert_eq!(straight, again);
}

#[test]
fn reset_returns_to_the_initial_state() {
    let mut sim = Sim::new(SimConfig::default(), 4).expect("sim");
    let fresh = bits(sim.output());
    for sp in script(1, 300) {
        sim.step(&sp);
    }
    sim.reset(4).expect("reset");
    assert_eq!(bits(sim.output()), fresh);
    assert_eq!(sim.output().step, 0);
}

#[test]
fn nan_inf_and_out_of_range_setpoints_are_clamped_counted_and_never_reach_the_physics() {
    let mut bad = Sim::new(SimConfig::default(), 2).expect("sim");
    let mut good = Sim::new(SimConfig::default(), 2).expect("sim");
    let pairs = [
        ([f64::NAN, 0.3, f64::NAN, 0.0], [0.0, 0.3, 0.0, 0.0]),
        (
            [f64::INFINITY, -7.0, 0.2, f64::NEG_INFINITY],
            [1.0, -1.0, 0.2, -1.0],
        ),
        ([2.0, 0.0, -1.5, 0.5], [1.0, 0.0, -1.0, 0.5]),
    ];
    for (raw, clean) in pairs {
        for _ in 0..60 {
            bad.step(&Setpoints::new(raw));
            good.step(&Setpoints::new(clean));
        }
    }
    let mut b = bad.output().clone();
    let g = good.output();
    assert_eq!(b.metrics.setpoints_rejected, 180.0);
    assert_eq!(g.metrics.setpoints_rejected, 0.0);
    b.metrics.setpoints_rejected = 0.0;
    assert_eq!(bits(&b), bits(g));
    assert!(b.tip.iter().all(|x| x.is_finite()));
}

#[test]
fn stepping_after_the_end_changes_nothing() {
    let cfg = SimConfig {
        max_exercise_time: 0.5,
        ..SimConfig::default()
    };
    let mut sim = Sim::new(cfg, 1).expect("sim");
    let mut ended = 0;
    for _ in 0..60 {
        ended += sim
            .step(&Setpoints::new([0.5; 4]))
            .events
            .iter()
            .filter(|e| matches!(e, excaval::sim::SimEvent::Ended { .. }))
            .count();
    }
    assert_eq!(ended, 1);
    assert!(sim.output().done);
    assert_eq!(sim.output().step, 30);
}

#[test]
fn invalid_configuration_is_an_error_not_a_panic() {
    let cfg = SimConfig {
        dt: f64::NAN,
        ..SimConfig::default()
    };
    assert!(Sim::new(cfg, 1).is_err());
    let mut cfg = SimConfig::default();
    cfg.course.gap = 0.5;
    assert!(Sim::new(cfg, 1).is_err());
}
