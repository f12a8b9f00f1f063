//! Where the arm points in a real session, read from Vortex's four track
//! ground pressures: the layout of the real course, which a Vortex file has
//! no swing angle for.
//!
//! Why it works: the undercarriage stands still in Arc Swipe, so the shift
//! of the load between its front and rear and between its left and right
//! follows the machine's centre of mass, and that moves with the swing: the
//! arm and a raised bucket outweigh the counterweight, so the centre of
//! mass lies on the arm's side. With the bucket off the ground (the ground
//! then carries none of the arm) the shifts trace an ellipse as the house
//! swings round. Its semi-axes differ (on the shared file 0.36 front to
//! rear, 0.24 side to side), for reasons one file cannot tell apart: the
//! supports' spacing, how Vortex splits a track's load, the reach used at
//! each bearing. So the bearing is read on the ellipse fitted to the file
//! itself ([`LoadEllipse::fit`]), not on the raw shifts. Left and right
//! are the columns' labels: the sign of every bearing rests on them.
//!
//! Frame: bearings are polar angles in the machine's frame at swing 0 (the
//! world frame of `sim::course`): 0 straight ahead, positive to the left
//! (counter-clockwise seen from above), rad.

use super::VortexSession;

/// The four pressure columns: front left, front right, rear left, rear
/// right.
pub const PRESSURE_COLUMNS: [&str; 4] = [
    "Tracks Ground Pressure Front Left",
    "Tracks Ground Pressure Front Right",
    "Tracks Ground Pressure Rear Left",
    "Tracks Ground Pressure Rear Right",
];

/// Bucket height above which the ground carries none of the arm, m (a
/// bucket resting on the ground takes the arm's weight off the tracks, so
/// those samples leave the fit and the bearings).
pub const BUCKET_UP_M: f64 = 0.3;

/// Least strength ([`Bearing::strength`]) of a shift that gives a bearing:
/// nearer the ellipse's centre the arm's side hardly shows (the bucket
/// held high and close), and the angle is noise.
pub const MIN_STRENGTH: f64 = 0.4;

/// How many samples either side of a goal's first sample its bearing may be
/// taken from, when that one gives none (real files are ≈ 1 Hz).
pub const GOAL_WINDOW_SAMPLES: usize = 3;

/// The load shift of one sample, fractions of the total: `(front − rear,
/// left − right) / total`.
pub type Shift = [f64; 2];

/// The shift of row `i` of `s`, if it has the four pressures and they add
/// up to more than zero.
pub fn shift(s: &VortexSession, i: usize) -> Option<Shift> {
    let [fl, fr, rl, rr] = PRESSURE_COLUMNS.map(|c| s.value(i, c));
    let (fl, fr, rl, rr) = (fl?, fr?, rl?, rr?);
    let total = fl + fr + rl + rr;
    (total > 0.0).then(|| [(fl + fr - rl - rr) / total, (fl + rl - fr - rr) / total])
}

/// Whether row `i` of `s` has the engine running and the bucket up.
fn bucket_up(s: &VortexSession, i: usize) -> bool {
    let running = s
        .value(i, "Engine RPM (%)")
        .is_some_and(|r| r > super::RUNNING_RPM);
    running && s.value(i, "Bucket Height").is_some_and(|h| h > BUCKET_UP_M)
}

/// An axis-aligned ellipse of load shifts: `centre` and `semi` axes, as
/// fractions of the total (front–rear first).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct LoadEllipse {
    /// Its centre: the shift with the arm's side balanced.
    pub centre: Shift,
    /// Its semi-axes along front–rear and left–right.
    pub semi: Shift,
}

/// One sample's bearing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bearing {
    /// Polar angle of the arm, rad (module doc's frame), in (−π, π].
    pub angle: f64,
    /// Distance of the shift from the centre in semi-axes: about 1 on the
    /// ellipse, 0 at its centre.
    pub strength: f64,
}

impl LoadEllipse {
    /// The least-squares ellipse `A x² + C y² + D x + E y = 1` through
    /// `points`; `None` for fewer than 8 points or when they do not lie
    /// round an ellipse.
    pub fn fit(points: &[Shift]) -> Option<Self> {
        if points.len() < 8 {
            return None;
        }
        let mut normal = nalgebra::Matrix4::<f64>::zeros();
        let mut rhs = nalgebra::Vector4::<f64>::zeros();
        for &[x, y] in points {
            let row = nalgebra::Vector4::new(x * x, y * y, x, y);
            normal += row * row.transpose();
            rhs += row;
        }
        let [a, c, d, e]: [f64; 4] = normal.lu().solve(&rhs)?.into();
        if a <= 0.0 || c <= 0.0 {
            return None;
        }
        let centre = [-d / (2.0 * a), -e / (2.0 * c)];
        let f = 1.0 + a * centre[0] * centre[0] + c * centre[1] * centre[1];
        let semi = [(f / a).sqrt(), (f / c).sqrt()];
        semi.iter()
            .all(|v| v.is_finite() && *v > 0.0)
            .then_some(Self { centre, semi })
    }

    /// The ellipse of every sample of `sessions` with the engine running and
    /// the bucket up (one machine, one file).
    pub fn of_sessions(sessions: &[VortexSession]) -> Option<Self> {
        let points: Vec<Shift> = sessions
            .iter()
            .flat_map(|s| {
                (0..s.times.len())
                    .filter_map(move |i| bucket_up(s, i).then(|| shift(s, i)).flatten())
            })
            .collect();
        Self::fit(&points)
    }

    /// The bearing of `shift` on this ellipse.
    pub fn bearing(&self, shift: Shift) -> Bearing {
        let x = (shift[0] - self.centre[0]) / self.semi[0];
        let y = (shift[1] - self.centre[1]) / self.semi[1];
        Bearing {
            angle: y.atan2(x),
            strength: x.hypot(y),
        }
    }
}

/// The bearings of one session's goals: entry `v − 1` is goal `v`'s (goal
/// 1 the start, once the bucket is up), then the end; each unwrapped to
/// the nearest turn from the one before, so differences are the swings
/// between goals. `None` where no sample near it gives one.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct GoalBearings {
    /// Session id.
    pub session: String,
    /// Bearing at each goal the session met, rad.
    pub goals: Vec<Option<f64>>,
    /// Bearing at the session's end, rad.
    pub end: Option<f64>,
    /// The shift's strength ([`Bearing::strength`], semi-axes) at each
    /// goal, from the nearest sample with the bucket up, however weak: the
    /// arm's moment, which grows with its reach (and with a load), so a path
    /// that keeps its bearing and changes it moved the bucket in or out.
    pub strengths: Vec<Option<f64>>,
    /// The strength at the end.
    pub end_strength: Option<f64>,
}

/// The readings of the samples with the bucket up near row `i`, nearest
/// first (within [`GOAL_WINDOW_SAMPLES`], the earlier of two as near).
fn readings_near<'a>(
    s: &'a VortexSession,
    ellipse: &'a LoadEllipse,
    i: usize,
) -> impl Iterator<Item = Bearing> + 'a {
    let n = s.times.len();
    (0..=GOAL_WINDOW_SAMPLES)
        .flat_map(move |d| [i.checked_sub(d), Some(i + d).filter(|j| *j < n && d > 0)])
        .flatten()
        .filter(move |&j| bucket_up(s, j))
        .filter_map(move |j| shift(s, j).map(|sh| ellipse.bearing(sh)))
}

/// Most goals a session's bearings are read for: a count beyond it is not
/// a course's (the real one has 11), and reading it would only spin.
pub const MAX_GOALS: usize = 1000;

/// [`GoalBearings`] of `s` on `ellipse`; `None` without the pressures or
/// the goal count.
pub fn goal_bearings(s: &VortexSession, ellipse: &LoadEllipse) -> Option<GoalBearings> {
    s.column(PRESSURE_COLUMNS[0])?;
    let goals = s.column(super::GOALS)?;
    let start = (0..s.times.len()).find(|&i| bucket_up(s, i))?;
    // Goal v's row is the first whose count reaches v (read by the values
    // it reaches, so a jump of two is two goals at one row).
    let mut rows = vec![start];
    for (i, r) in s.rows.iter().enumerate() {
        while rows.len() < MAX_GOALS && r[goals] >= (rows.len() + 1) as f64 - 0.5 {
            rows.push(i);
        }
    }
    rows.push(s.times.len().checked_sub(1)?);
    let mut last: Option<f64> = None;
    let (mut bearings, mut strengths): (Vec<Option<f64>>, Vec<Option<f64>>) = rows
        .into_iter()
        .map(|i| {
            let mut near = readings_near(s, ellipse, i);
            let nearest = near.next();
            let strength = nearest.map(|b| b.strength);
            let readable = |b: &Bearing| b.strength >= MIN_STRENGTH;
            let Some(b) = nearest.filter(readable).or_else(|| near.find(readable)) else {
                return (None, strength);
            };
            let unwrapped =
                last.map_or(b.angle, |l| l + crate::sim::course::wrap_angle(b.angle - l));
            last = Some(unwrapped);
            (Some(unwrapped), strength)
        })
        .unzip();
    let (end, end_strength) = (bearings.pop().flatten(), strengths.pop().flatten());
    Some(GoalBearings {
        session: s.id.clone(),
        goals: bearings,
        end,
        strengths,
        end_strength,
    })
}

/// What a file shows of its course: the ellipse its bearings are read on,
/// every session's goal bearings, and, over the sessions that completed
/// the course ([`super::completed`]), the median bearing of each goal and
/// of the end, rad.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CourseReading {
    /// The file's ellipse of shifts.
    pub ellipse: LoadEllipse,
    /// Each session's bearings, in file order (sessions without the
    /// pressures left out).
    pub sessions: Vec<GoalBearings>,
    /// Median over the completed sessions of each goal's bearing, rad.
    pub goals: Vec<Option<f64>>,
    /// Median over the completed sessions of the end's bearing, rad.
    pub end: Option<f64>,
    /// Median over the completed sessions of each goal's strength.
    pub strengths: Vec<Option<f64>>,
    /// Median over the completed sessions of the end's strength.
    pub end_strength: Option<f64>,
}

/// The [`CourseReading`] of a file's sessions; `None` when they do not
/// have the pressures, or too few samples with the bucket up to fit the
/// ellipse.
pub fn read_course(sessions: &[VortexSession]) -> Option<CourseReading> {
    let ellipse = LoadEllipse::of_sessions(sessions)?;
    let completed = super::completed(sessions);
    let mut read = Vec::new();
    let mut finished = Vec::new();
    for (s, done) in sessions.iter().zip(completed) {
        if let Some(b) = goal_bearings(s, &ellipse) {
            if done {
                finished.push(b.clone());
            }
            read.push(b);
        }
    }
    let median = |values: Vec<f64>| crate::stats::median(&values);
    let goal_count = finished.iter().map(|b| b.goals.len()).max().unwrap_or(0);
    let per_goal = |of: fn(&GoalBearings) -> &Vec<Option<f64>>| -> Vec<Option<f64>> {
        (0..goal_count)
            .map(|v| {
                median(
                    finished
                        .iter()
                        .filter_map(|b| of(b).get(v).copied().flatten())
                        .collect(),
                )
            })
            .collect()
    };
    let (goals, strengths) = (per_goal(|b| &b.goals), per_goal(|b| &b.strengths));
    let end = median(finished.iter().filter_map(|b| b.end).collect());
    let end_strength = median(finished.iter().filter_map(|b| b.end_strength).collect());
    Some(CourseReading {
        ellipse,
        sessions: read,
        goals,
        end,
        strengths,
        end_strength,
    })
}

#[cfg(test)]
#[path = "bearing_tests.rs"]
mod tests;
