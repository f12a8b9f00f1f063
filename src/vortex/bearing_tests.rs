use super::*;

/// An ellipse unlike the unit circle, off centre (the shared file's is
/// about this: semi-axes 0.36 and 0.24, centre near −0.04, +0.01).
const ELLIPSE: LoadEllipse = LoadEllipse {
    centre: [-0.04, 0.03],
    semi: [0.38, 0.27],
};

fn shift_at(angle: f64, strength: f64) -> Shift {
    [
        ELLIPSE.centre[0] + strength * ELLIPSE.semi[0] * angle.cos(),
        ELLIPSE.centre[1] + strength * ELLIPSE.semi[1] * angle.sin(),
    ]
}

/// Four pressures adding up to `total` with the load shift `s`.
fn pressures(s: Shift, total: f64) -> [f64; 4] {
    let q = total / 4.0;
    [
        q * (1.0 + s[0] + s[1]),
        q * (1.0 + s[0] - s[1]),
        q * (1.0 - s[0] + s[1]),
        q * (1.0 - s[0] - s[1]),
    ]
}

/// A 1 Hz session of `(angle rad, strength, bucket height m, goals)` rows,
/// the engine running throughout.
fn session(rows: &[(f64, f64, f64, f64)]) -> VortexSession {
    let mut columns: Vec<String> = PRESSURE_COLUMNS.iter().map(|c| c.to_string()).collect();
    columns.extend(["Bucket Height", "Engine RPM (%)", super::super::GOALS].map(String::from));
    VortexSession {
        id: "fixture".into(),
        trainee: None,
        header: Vec::new(),
        file_score: None,
        columns,
        times: (0..rows.len()).map(|i| i as f64).collect(),
        rows: rows
            .iter()
            .map(|&(a, k, h, g)| {
                let mut r = pressures(shift_at(a, k), 245_643.0).to_vec();
                r.extend([h, 1800.0, g]);
                r
            })
            .collect(),
    }
}

#[test]
fn the_fit_recovers_an_ellipse_of_shifts() {
    let points: Vec<Shift> = (0..24).map(|k| shift_at(k as f64 * 0.26, 1.0)).collect();
    let fit = LoadEllipse::fit(&points).expect("an ellipse");
    for i in 0..2 {
        assert!((fit.centre[i] - ELLIPSE.centre[i]).abs() < 1e-9, "{fit:?}");
        assert!((fit.semi[i] - ELLIPSE.semi[i]).abs() < 1e-9, "{fit:?}");
    }
    assert_eq!(LoadEllipse::fit(&points[..7]), None, "too few points");
    let line: Vec<Shift> = (0..20).map(|k| [k as f64 * 0.01, 0.0]).collect();
    assert_eq!(LoadEllipse::fit(&line), None, "no ellipse through a line");
}

#[test]
fn a_shift_reads_back_its_bearing_on_the_ellipse_not_on_the_raw_axes() {
    for k in 0..12 {
        let angle = -3.0 + k as f64 * 0.5;
        let b = ELLIPSE.bearing(shift_at(angle, 0.8));
        assert!(
            (b.angle - angle).abs() < 1e-12,
            "{angle} read as {}",
            b.angle
        );
        assert!((b.strength - 0.8).abs() < 1e-12);
        // The raw shifts' angle is not the bearing off the axes.
        let s = shift_at(angle, 0.8);
        let raw = (s[1] - ELLIPSE.centre[1]).atan2(s[0] - ELLIPSE.centre[0]);
        if (angle.sin() * angle.cos()).abs() > 0.3 {
            assert!((raw - angle).abs() > 0.05, "{angle}: raw {raw}");
        }
    }
}

#[test]
fn goal_bearings_follow_a_swing_clockwise_past_the_back_and_skip_a_bucket_on_the_ground() {
    // The arm swings clockwise (decreasing angle) at 0.1 rad/s from straight
    // ahead, right round past the back (−π); goals every 10 s from 5 s.
    let mut rows: Vec<(f64, f64, f64, f64)> = (0..62)
        .map(|t| {
            let goals = 1.0 + ((t as f64 - 5.0) / 10.0).floor().max(-1.0) + 1.0;
            (-0.1 * t as f64, 1.0, 1.0, goals.min(7.0))
        })
        .collect();
    // The bucket rests on the ground for the first 2 s (the start is once
    // it is up) and at goal 3's first sample (the one before gives it).
    for r in &mut rows[..2] {
        r.2 = 0.0;
    }
    rows[15].2 = 0.1;
    let s = session(&rows);
    let b = goal_bearings(&s, &ELLIPSE).expect("bearings");
    assert_eq!(b.goals.len(), 7);
    let want = [-0.2, -0.5, -1.4, -2.5, -3.5, -4.5, -5.5];
    for (v, (got, want)) in b.goals.iter().zip(want).enumerate() {
        let got = got.expect("a bearing");
        assert!((got - want).abs() < 1e-9, "goal {}: {got} ≠ {want}", v + 1);
    }
    let end = b.end.expect("an end bearing");
    assert!((end + 6.1).abs() < 1e-9, "unwrapped past −π: {end}");
}

#[test]
fn a_weak_shift_gives_no_bearing_and_a_file_without_pressures_none_at_all() {
    // Strength under the threshold all round goal 2 (the bucket held close).
    let rows: Vec<(f64, f64, f64, f64)> = (0..20)
        .map(|t| {
            let k = if (6..=14).contains(&t) { 0.2 } else { 1.0 };
            (0.0, k, 1.0, if t >= 10 { 2.0 } else { 1.0 })
        })
        .collect();
    let s = session(&rows);
    let b = goal_bearings(&s, &ELLIPSE).expect("bearings");
    assert_eq!(b.goals.len(), 2);
    assert!(b.goals[0].is_some_and(|a| a.abs() < 1e-12), "{:?}", b.goals);
    assert_eq!(b.goals[1], None, "no bearing from weak shifts");
    // Its strength is read all the same: the arm held close.
    assert!(
        b.strengths[1].is_some_and(|k| (k - 0.2).abs() < 1e-9),
        "{:?}",
        b.strengths
    );
    assert!(b.end_strength.is_some_and(|k| (k - 1.0).abs() < 1e-9));
    let mut bare = s.clone();
    bare.columns[0] = "Something else".into();
    assert_eq!(goal_bearings(&bare, &ELLIPSE), None);
}

#[test]
fn a_count_that_jumps_is_read_by_the_values_it_reaches_and_a_huge_one_does_not_spin() {
    // The count jumps from 1 to 3 at 5 s: goals 2 and 3 share that row.
    let rows: Vec<(f64, f64, f64, f64)> = (0..10)
        .map(|t| (-0.1 * t as f64, 1.0, 1.0, if t >= 5 { 3.0 } else { 1.0 }))
        .collect();
    let b = goal_bearings(&session(&rows), &ELLIPSE).expect("bearings");
    assert_eq!(b.goals.len(), 3);
    assert_eq!(b.goals[1], b.goals[2]);
    assert!(b.goals[1].is_some_and(|a| (a + 0.5).abs() < 1e-9));
    // A count no course has is read up to MAX_GOALS, at once.
    let rows: Vec<(f64, f64, f64, f64)> = (0..10)
        .map(|t| (0.0, 1.0, 1.0, if t >= 5 { 1e12 } else { 1.0 }))
        .collect();
    let b = goal_bearings(&session(&rows), &ELLIPSE).expect("bearings");
    assert_eq!(b.goals.len(), MAX_GOALS);
}
