//! Tests of the per-session features and diagnostics.

use super::*;

#[test]
fn feature_names_are_unique_and_match_the_output() {
    let mut seen = std::collections::HashSet::new();
    assert!(FEATURES
        .iter()
        .chain(&DIAGNOSTICS)
        .all(|f| seen.insert(f.name)));
    let s = vec![(0.0, Metrics::default()), (1.0, Metrics::default())];
    assert_eq!(features(&s).expect("features").len(), FEATURES.len());
}

#[test]
fn burstiness_counts_rises_with_a_neighbour_within_two_seconds() {
    let t: Vec<f64> = (0..10).map(f64::from).collect();
    // Counter a rises at 1 and 8; counter b at 2 (by two); nothing else.
    let a = vec![0., 1., 1., 1., 1., 1., 1., 1., 2., 2.];
    let b = vec![0., 0., 2., 2., 2., 2., 2., 2., 2., 2.];
    // Rises at 1, 2, 2, 8: the first three burst, the one at 8 not.
    assert_eq!(burstiness(&t, &[a.clone(), b]), 0.75);
    assert_eq!(burstiness(&t, &[a]), 0.0);
    assert_eq!(burstiness(&t, &[vec![0.0; 10]]), 0.0);
}

#[test]
fn no_samples_is_an_error() {
    assert!(matches!(features(&[]), Err(FidelityError::NoSamples)));
    assert!(matches!(
        diagnostics(&[], true),
        Err(FidelityError::NoSamples)
    ));
}

/// A session at 1 Hz: engine off for the first 2 s, then running with
/// the torque and the bucket's height given per running second.
fn session(torque: &[f64], height: &[f64]) -> Vec<(f64, Metrics)> {
    let mut out = Vec::new();
    for k in 0..2 {
        let m = Metrics {
            bucket_height: 9.0,
            ..Metrics::default()
        };
        out.push((f64::from(k), m));
    }
    for (k, (t, h)) in torque.iter().zip(height).enumerate() {
        let m = Metrics {
            engine_rpm: 1800.0,
            engine_torque: *t,
            bucket_height: *h,
            ..Metrics::default()
        };
        out.push((2.0 + k as f64, m));
    }
    out
}

#[test]
fn diagnostics_read_the_running_seconds_only() {
    // 21 running seconds: torque 200…400 N·m in steps of 10; the
    // bucket at 1 m, lifted by 0.5 m a second from second 10 to 14
    // (four moving seconds), then held at 3 m; the engine-off samples'
    // 9 m never counts.
    let torque: Vec<f64> = (0..21).map(|k| 200.0 + 10.0 * f64::from(k)).collect();
    let height: Vec<f64> = (0..21)
        .map(|k| match k {
            0..=10 => 1.0,
            11..=14 => 1.0 + 0.5 * f64::from(k - 10),
            _ => 3.0,
        })
        .collect();
    let d = diagnostics(&session(&torque, &height), true).expect("diagnostics");
    assert_eq!(d.len(), DIAGNOSTICS.len());
    let get = |name: &str| {
        d[DIAGNOSTICS
            .iter()
            .position(|f| f.name == name)
            .expect("name")]
    };
    assert_eq!(get("torque_median"), Some(300.0));
    assert_eq!(get("torque_p99"), Some(400.0));
    assert_eq!(get("moving_share"), Some(4.0 / 20.0));
    assert_eq!(get("bucket_low"), Some(1.0));
    assert_eq!(get("bucket_high"), Some(3.0));
    // Without the height column the bucket's diagnostics are
    // undefined, the engine's still read.
    let d = diagnostics(&session(&torque, &height), false).expect("diagnostics");
    assert_eq!(d[0], Some(300.0));
    assert!(d[2..5].iter().all(Option::is_none), "{d:?}");
    // An engine that never runs defines none of them.
    let off = vec![(0.0, Metrics::default()), (1.0, Metrics::default())];
    let d = diagnostics(&off, true).expect("diagnostics");
    assert!(d.iter().all(Option::is_none), "{d:?}");
}

#[test]
fn after_last_goal_is_the_final_paths_time_in_a_session_that_met_every_goal() {
    let t: Vec<f64> = (0..40).map(f64::from).collect();
    // The start (1), then one goal a second from t = 10 to 19: 11 at
    // t = 19, then 20 s more.
    let all: Vec<f64> = t.iter().map(|&x| (x - 8.0).clamp(1.0, 11.0)).collect();
    assert_eq!(all[19], 11.0);
    assert_eq!(after_last_goal(&t, &all), Some(20.0));
    // One goal short: undefined, whatever came after it.
    let short: Vec<f64> = all.iter().map(|g| g.min(10.0)).collect();
    assert_eq!(after_last_goal(&t, &short), None);
    // Ended on the last goal: no final path.
    assert_eq!(after_last_goal(&t[..20], &all[..20]), Some(0.0));
}

#[test]
fn lift_paths_ratio_sets_the_paths_that_change_arc_against_the_others() {
    // Goal times 0 (the start), then paths of 10 s, except the default
    // course's five lifts (to gates 2, 3, 5, 6 and 8) of 30 s.
    let mut goals_at = vec![0.0];
    for g in 0..10 {
        let d = if [2, 3, 5, 6, 8].contains(&g) {
            30.0
        } else {
            10.0
        };
        goals_at.push(goals_at[g] + d);
    }
    let end = goals_at[10] + 5.0;
    let t: Vec<f64> = (0..=end as usize).map(|x| x as f64).collect();
    let goals: Vec<f64> = t
        .iter()
        .map(|&x| 1.0 + goals_at[1..].iter().filter(|&&g| g <= x).count() as f64)
        .collect();
    assert_eq!(lift_paths_ratio(&t, &goals), Some(3.0));
    let short: Vec<f64> = goals.iter().map(|g| g.min(10.0)).collect();
    assert_eq!(lift_paths_ratio(&t, &short), None);
    // Read by the values the count reaches: a dip and re-rise changes
    // nothing, and a goal counted a sample early moves its own time only
    // (its low path shorter, the lift after it longer).
    let mut dipped = goals.clone();
    dipped[25] -= 1.0;
    assert_eq!(lift_paths_ratio(&t, &dipped), Some(3.0));
    let k = goals.iter().position(|&g| g >= 3.0).expect("goal 3");
    let mut jump = goals.clone();
    jump[k - 1] = jump[k];
    let r = lift_paths_ratio(&t, &jump).expect("every goal");
    assert!(r > 3.0, "{r}");
    assert_eq!(after_last_goal(&t, &dipped), after_last_goal(&t, &goals));
}

#[test]
fn early_infractions_is_the_share_of_rises_in_the_first_quarter() {
    // A 400-s session: poles touched at 30 and 31 s, an environment
    // collision at 100 s and two at once at 300 s: 3 of 5 rises in its
    // first quarter (100 s).
    let samples: Vec<(f64, Metrics)> = (0..=400)
        .map(|k| {
            let t = f64::from(k);
            let m = Metrics {
                poles_touched: f64::from(u8::from(t >= 30.0) + u8::from(t >= 31.0)),
                environment_collisions: f64::from(u8::from(t >= 100.0) + 2 * u8::from(t >= 300.0)),
                ..Metrics::default()
            };
            (t, m)
        })
        .collect();
    let k = DIAGNOSTICS
        .iter()
        .position(|f| f.name == "early_infractions")
        .expect("name");
    let d = diagnostics(&samples, false).expect("diagnostics");
    assert_eq!(d[k], Some(3.0 / 5.0));
    // Rises spread evenly give a quarter, whatever the session's length
    // (the regression: a fixed 120-s window read short sessions as early).
    for (length, every) in [(400, 10), (1600, 40)] {
        let even: Vec<(f64, Metrics)> = (0..=length)
            .map(|k| {
                let m = Metrics {
                    balls_knocked: f64::from(k / every),
                    ..Metrics::default()
                };
                (f64::from(k), m)
            })
            .collect();
        assert_eq!(
            diagnostics(&even, false).expect("diagnostics")[k],
            Some(0.25)
        );
    }
    // No rise, no share.
    let quiet: Vec<(f64, Metrics)> = (0..10)
        .map(|k| (f64::from(k), Metrics::default()))
        .collect();
    assert_eq!(diagnostics(&quiet, false).expect("diagnostics")[k], None);
}
