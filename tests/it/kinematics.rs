//! Joint limits, the reach envelope and load holding, on the simulated machine.

use crate::common::{drive_to, hold};
use excaval::sim::kinematics::{arm_plane, tip_world};
use excaval::sim::machine::JOINT_LIMITS;
use excaval::{Setpoints, Sim, SimConfig};

/// Documented maximum reach at ground level (module docs of `sim::machine`), m.
const MAX_REACH_AT_GROUND: f64 = 9.95;
/// Documented maximum reach at any height, m.
const MAX_REACH: f64 = 10.19;

/// Joint angles of the farthest teeth position with the teeth on the ground
/// (or at any height), by a scan of the joint ranges.
fn farthest(at_ground: bool) -> ([f64; 4], f64) {
    let mut best = ([0.0; 4], 0.0);
    let n = 240;
    let lerp = |l: [f64; 2], k: usize| l[0] + (l[1] - l[0]) * k as f64 / n as f64;
    for a in 0..=n {
        for c in 0..=n {
            // Reach is largest with the stick at its extended limit.
            let q = [
                0.0,
                lerp(JOINT_LIMITS[1], a),
                JOINT_LIMITS[2][1],
                lerp(JOINT_LIMITS[3], c),
            ];
            let p = arm_plane(&q).tip;
            if (!at_ground || p.y.abs() < 0.03) && p.x > best.1 {
                best = (q, p.x);
            }
        }
    }
    best
}

#[test]
fn documented_reach_matches_the_kinematics() {
    let (_, ground) = farthest(true);
    let (_, any) = farthest(false);
    assert!(
        (ground - MAX_REACH_AT_GROUND).abs() / MAX_REACH_AT_GROUND < 0.01,
        "{ground}"
    );
    assert!((any - MAX_REACH).abs() / MAX_REACH < 0.01, "{any}");
}

#[test]
fn simulated_reach_envelope_matches_the_documented_dimensions_within_2_percent() {
    // The farthest pose at any height: the teeth stay clear of the ground
    // (at ground level the bucket shell, not the teeth, meets the ground first).
    let (q, _) = farthest(false);
    let mut sim = Sim::new(SimConfig::default(), 1).expect("sim");
    // Swing away from the course's poles first (they stand in front).
    let mut target = q;
    target[0] = std::f64::consts::PI;
    drive_to(&mut sim, &[target[0], 0.6, -1.6, -1.0], 1.0, 6.0);
    drive_to(&mut sim, &target, 1.0, 10.0);
    let o = sim.output();
    let r = o.tip[0].hypot(o.tip[1]);
    assert!(
        (r - MAX_REACH).abs() / MAX_REACH < 0.02,
        "reach {r}, tip {:?}",
        o.tip
    );
    assert_eq!(o.metrics.environment_collisions, 0.0);
    // The simulated teeth sit where the kinematics put them for the
    // simulated joint angles.
    let qs: [f64; 4] = std::array::from_fn(|i| o.joints[i].angle);
    let fk = tip_world(&qs);
    let d =
        ((fk.x - o.tip[0]).powi(2) + (fk.y - o.tip[1]).powi(2) + (fk.z - o.tip[2]).powi(2)).sqrt();
    assert!(d < 0.02, "FK and simulation differ by {d} m");
}

#[test]
fn joint_limits_hold_at_full_command() {
    let mut sim = Sim::new(SimConfig::default(), 1).expect("sim");
    // Turn away from the poles, then drive each arm function to both ends.
    drive_to(&mut sim, &[std::f64::consts::PI, 0.6, -1.6, 0.3], 1.0, 6.0);
    for f in 1..4 {
        for dir in [1.0, -1.0] {
            let mut u = [0.0; 4];
            u[f] = dir;
            let mut reached = sim.output().joints[f].angle;
            for _ in 0..(10 * 60) {
                let o = sim.step(&Setpoints::new(u));
                let a = o.joints[f].angle;
                assert!(
                    a >= JOINT_LIMITS[f][0] - 0.01 && a <= JOINT_LIMITS[f][1] + 0.01,
                    "function {f} at {a} outside {:?}",
                    JOINT_LIMITS[f]
                );
                reached = if dir > 0.0 {
                    reached.max(a)
                } else {
                    reached.min(a)
                };
            }
            let limit = if dir > 0.0 {
                JOINT_LIMITS[f][1]
            } else {
                JOINT_LIMITS[f][0]
            };
            if f == 1 && dir < 0.0 {
                // The boom's lower limit is for digging below grade; on flat
                // ground the bucket meets the ground first.
                continue;
            }
            assert!(
                (reached - limit).abs() < 0.03,
                "function {f} reached {reached}, limit {limit}"
            );
        }
        // Back to the middle before the next function, bucket opened so it
        // clears the boom when the stick folds in.
        drive_to(&mut sim, &[std::f64::consts::PI, 0.6, -1.6, 0.3], 1.0, 6.0);
    }
}

/// Documented drift bounds with zero command over 10 s.
const MAX_JOINT_DRIFT: f64 = 0.0087; // 0.5°
const MAX_TIP_DRIFT: f64 = 0.05; // m

#[test]
fn zero_command_holds_the_extended_arm_within_the_documented_drift() {
    let mut sim = Sim::new(SimConfig::default(), 1).expect("sim");
    drive_to(&mut sim, &[std::f64::consts::PI, 0.6, -1.6, -1.0], 1.0, 6.0);
    // Arm stretched out 9.6 m, teeth 1.8 m above ground: the largest gravity load.
    drive_to(
        &mut sim,
        &[std::f64::consts::PI, 0.35, -0.75, -0.4],
        0.8,
        8.0,
    );
    assert!(sim.output().tip[2] > 1.0, "clear of the ground");
    hold(&mut sim, Setpoints::default(), 5.0);
    let before = sim.output().clone();
    hold(&mut sim, Setpoints::default(), 10.0);
    let after = sim.output();
    for f in 0..4 {
        let d = (after.joints[f].angle - before.joints[f].angle).abs();
        assert!(d < MAX_JOINT_DRIFT, "function {f} drifted {d} rad");
    }
    let tip_drift = (0..3)
        .map(|i| (after.tip[i] - before.tip[i]).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(tip_drift < MAX_TIP_DRIFT, "teeth drifted {tip_drift} m");
    // And the hold really carries a load: the boom actuator is working.
    assert!(
        after.joints[1].torque > 100_000.0,
        "boom torque {}",
        after.joints[1].torque
    );
}
