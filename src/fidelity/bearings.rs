//! Our own course read the way the real one is read: scripted sessions
//! recorded as Vortex files would record them, with the four track ground
//! pressures our machine's pose gives (`sim::track_load`), so that
//! `vortex::bearing` — the code that read the real course's bearings and
//! strengths — reads ours too. Two uses: it checks the reader on a course
//! whose gates we know (the bearings it reads lie at our gates' angles),
//! and it puts our course's bearings and strengths beside the real ones
//! (`excaval bearings --simulate`; docs/SIMULATOR.md, "Reach gates").

use crate::operators::{ScriptedOperator, Style};
use crate::sim::track_load::track_pressures;
use crate::sim::{Course, Sim, SimConfig, SimError, RECORD_EVERY};
use crate::vortex::bearing::PRESSURE_COLUMNS;
use crate::vortex::{VortexSession, GOALS};

/// The columns a recorded session has: the four pressures, then what the
/// bearing code reads beside them.
fn columns() -> Vec<String> {
    PRESSURE_COLUMNS
        .iter()
        .chain(&["Engine RPM (%)", "Bucket Height", GOALS])
        .map(|c| c.to_string())
        .collect()
}

/// One session of `style` on the course `config` lays from `seed`, to its
/// end, recorded every [`RECORD_EVERY`] steps (10 Hz) as a Vortex session
/// with the columns the bearing code reads.
pub fn recorded_session(
    config: &SimConfig,
    seed: u64,
    style: Style,
) -> Result<VortexSession, SimError> {
    let mut sim = Sim::new(config.clone(), seed)?;
    let mut operator = ScriptedOperator::new(style, sim.course());
    let mut session = VortexSession {
        id: format!("{style:?} seed {seed}").to_lowercase(),
        trainee: None,
        header: Vec::new(),
        file_score: None,
        columns: columns(),
        times: Vec::new(),
        rows: Vec::new(),
    };
    for step in 0.. {
        let setpoints = operator.act_in(&sim);
        let done = sim.step(&setpoints).done;
        // An operator that has given up ends its session, as a headless
        // one does (`operators::headless`).
        let done = done || operator.gave_up();
        if step % RECORD_EVERY == 0 || done {
            let out = sim.output();
            let q: [f64; 4] = std::array::from_fn(|i| out.joints[i].angle);
            let m = &out.metrics;
            let mut row = track_pressures(&q).to_vec();
            row.extend([m.engine_rpm, m.bucket_height, m.goals_met]);
            session.times.push(sim.output().time);
            session.rows.push(row);
        }
        if done {
            break;
        }
    }
    Ok(session)
}

/// [`recorded_session`] on each of `seeds`.
pub fn recorded_sessions(
    config: &SimConfig,
    seeds: &[u64],
    style: Style,
) -> Result<Vec<VortexSession>, SimError> {
    seeds
        .iter()
        .map(|&seed| recorded_session(config, seed, style))
        .collect()
}

/// How far the bearings `reading` read for our sessions on course seeds
/// `seeds` (in order, as [`recorded_sessions`] made them) lie from the
/// gates as laid, rad: `|read − laid|` wrapped, for every gate read, sorted.
/// The reader's own error on a course whose gates we know.
pub fn reader_errors(
    config: &SimConfig,
    seeds: &[u64],
    reading: &crate::vortex::bearing::CourseReading,
) -> Result<Vec<f64>, SimError> {
    let mut errors = Vec::new();
    for (session, &seed) in reading.sessions.iter().zip(seeds) {
        // The layout alone (as `Sim::new` draws it), not a physics world.
        let course = Course::generate(&config.course, seed)?;
        for (gate, read) in course.gates.iter().zip(session.goals.iter().skip(1)) {
            if let Some(b) = read {
                errors.push(crate::sim::course::wrap_angle(b - gate.angle).abs());
            }
        }
    }
    errors.sort_by(f64::total_cmp);
    Ok(errors)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::course::wrap_angle;
    use crate::vortex::bearing::read_course;

    /// Guards the reader of the real course's bearings on a course whose
    /// gates we know: on the course round the machine, the bearings it
    /// reads from our own pressures lie within 0.3 rad of our gates'
    /// angles (0.27 at worst on this seed: the ellipse fitted to one
    /// session's uneven swing is off centre), in the course's order.
    #[test]
    fn the_bearing_reader_finds_our_gates_where_we_laid_them() {
        let config = SimConfig {
            course: crate::sim::CourseParams::round_the_machine(),
            ..SimConfig::default()
        };
        let seed = 1;
        let sessions = recorded_sessions(&config, &[seed], Style::Smooth).expect("valid");
        let reading = read_course(&sessions).expect("a reading");
        let course = Sim::new(config.clone(), seed)
            .expect("valid")
            .course()
            .clone();
        assert_eq!(reading.goals.len(), course.goal_count());
        for (g, gate) in course.gates.iter().enumerate() {
            let read = reading.goals[g + 1].expect("a bearing at every gate");
            let off = wrap_angle(read - gate.angle).abs();
            assert!(
                off < 0.3,
                "gate {g}: read {read:.3}, laid {:.3}",
                gate.angle
            );
        }
        let read: Vec<f64> = reading.goals.iter().flatten().copied().collect();
        assert!(read.windows(2).all(|w| w[1] < w[0]), "clockwise: {read:?}");
        let errors = reader_errors(&config, &[seed], &reading).expect("valid");
        assert_eq!(errors.len(), course.gates.len());
        assert!(errors.last().is_some_and(|e| *e < 0.3), "{errors:?}");
    }
}
