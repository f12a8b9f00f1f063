//! Validation of the simulator configuration: the physical domain of every
//! field of every section, checked by [`SimConfig::validate`] (which
//! [`super::Sim::new`] calls), so no configuration reaches the physics, the
//! hydraulics or the engine with a value that could panic, hang or produce
//! non-finite figures.
//!
//! Domains are bands, not just signs: lengths and masses go to rapier as
//! `f32`, where a tiny positive `f64` becomes zero and a huge one infinite.
//! The bands are generous (orders of magnitude around the defaults) and are
//! listed in `docs/SIMULATOR.md`, section Configuration.

use std::fmt;

use super::machine::JOINT_LIMITS;
use super::SimConfig;

/// Allowed physics step `dt`, inclusive, s.
pub const DT_RANGE: [f64; 2] = [1e-4, 0.05];

/// The most physics steps a configuration may imply: `max_exercise_time / dt`
/// (a session ends at `max_exercise_time` at the latest). One million is
/// 4.6 h of simulated time at the default 60 Hz, and bounds how long any
/// headless session can run.
pub const MAX_STEPS: u64 = 2_000_000;

/// Allowed initial swing angle, inclusive, rad (one turn either way; the
/// swing itself is unlimited).
pub const SWING_RANGE: [f64; 2] = [-std::f64::consts::TAU, std::f64::consts::TAU];

/// A configuration value outside its domain.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// A field is outside its domain.
    #[error("{field} = {value}: {why}")]
    Invalid {
        /// Path of the field, e.g. `hydraulics.max_torque[1]`.
        field: String,
        /// The value given, as written in the message.
        value: String,
        /// What is allowed.
        why: String,
    },
}

impl ConfigError {
    /// An error for `field` holding `value`, explained by `why`.
    pub fn invalid(
        field: impl Into<String>,
        value: impl fmt::Display,
        why: impl Into<String>,
    ) -> Self {
        Self::Invalid {
            field: field.into(),
            value: value.to_string(),
            why: why.into(),
        }
    }

    /// The path of the offending field.
    pub fn field(&self) -> &str {
        match self {
            Self::Invalid { field, .. } => field,
        }
    }
}

/// A band of finite reals, each end open or closed, with its unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Domain {
    /// Lower end.
    pub lo: f64,
    /// Whether the lower end itself is excluded.
    pub lo_open: bool,
    /// Upper end.
    pub hi: f64,
    /// Unit, for messages (empty for dimensionless).
    pub unit: &'static str,
}

impl Domain {
    /// `[lo, hi]` in `unit`.
    pub const fn closed(lo: f64, hi: f64, unit: &'static str) -> Self {
        Self {
            lo,
            lo_open: false,
            hi,
            unit,
        }
    }

    /// `(lo, hi]` in `unit`.
    pub const fn above(lo: f64, hi: f64, unit: &'static str) -> Self {
        Self {
            lo,
            lo_open: true,
            hi,
            unit,
        }
    }

    /// Whether `v` is finite and inside.
    pub fn contains(&self, v: f64) -> bool {
        let lo_ok = if self.lo_open {
            v > self.lo
        } else {
            v >= self.lo
        };
        v.is_finite() && lo_ok && v <= self.hi
    }

    /// `Ok` when `v` is inside, else the error naming `field`.
    pub fn check(&self, field: &str, v: f64) -> Result<(), ConfigError> {
        if self.contains(v) {
            Ok(())
        } else {
            Err(ConfigError::invalid(
                field,
                num(v),
                format!("must be {self}"),
            ))
        }
    }

    /// [`Domain::check`] on every element, named `field[i]`.
    pub fn check_each(&self, field: &str, values: &[f64]) -> Result<(), ConfigError> {
        for (i, v) in values.iter().enumerate() {
            self.check(&format!("{field}[{i}]"), *v)?;
        }
        Ok(())
    }
}

impl fmt::Display for Domain {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let open = if self.lo_open { '(' } else { '[' };
        write!(f, "in {open}{}, {}]", num(self.lo), num(self.hi))?;
        if !self.unit.is_empty() {
            write!(f, " {}", self.unit)?;
        }
        Ok(())
    }
}

/// `v` as a message shows it: integers plainly, very large or small
/// magnitudes in exponent form (`1e-300`, not 300 zeros).
pub fn num(v: f64) -> String {
    let a = v.abs();
    let integer = v == v.trunc() && a < 1e7;
    if v.is_finite() && a != 0.0 && !integer && !(1e-4..1e7).contains(&a) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// `Ok` when the count `v` is in `lo..=hi`, else the error naming `field`.
pub fn check_count(field: &str, v: usize, lo: usize, hi: usize) -> Result<(), ConfigError> {
    if (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(ConfigError::invalid(
            field,
            v,
            format!("must be an integer in [{lo}, {hi}]"),
        ))
    }
}

/// Domain of `max_exercise_time` before the step bound, s.
const MAX_EXERCISE_TIME: Domain = Domain::above(0.0, 1e9, "s");
/// Domain of each servo stiffness, 1/s².
const SERVO_STIFFNESS: Domain = Domain::closed(1.0, 1e6, "1/s²");
/// Domain of each servo damping, 1/s.
const SERVO_DAMPING: Domain = Domain::closed(0.0, 1e5, "1/s");
/// Domain of `servo_lead`, rad.
const SERVO_LEAD: Domain = Domain::closed(1e-3, 0.5, "rad");

impl SimConfig {
    /// Check every field of every section against its domain (see the
    /// module documentation); the first violation is the error.
    pub fn validate(&self) -> Result<(), ConfigError> {
        Domain::closed(DT_RANGE[0], DT_RANGE[1], "s").check("dt", self.dt)?;
        MAX_EXERCISE_TIME.check("max_exercise_time", self.max_exercise_time)?;
        let steps = (self.max_exercise_time / self.dt).ceil();
        if steps > MAX_STEPS as f64 {
            return Err(ConfigError::invalid(
                "max_exercise_time",
                num(self.max_exercise_time),
                format!(
                    "implies {steps:.0} steps of dt = {} s; at most {MAX_STEPS} \
                     (max_exercise_time ≤ {MAX_STEPS} · dt)",
                    num(self.dt)
                ),
            ));
        }
        Domain::closed(SWING_RANGE[0], SWING_RANGE[1], "rad")
            .check("initial_joints[0]", self.initial_joints[0])?;
        for (i, (q, lim)) in self
            .initial_joints
            .iter()
            .zip(JOINT_LIMITS)
            .enumerate()
            .skip(1)
        {
            Domain::closed(lim[0], lim[1], "rad (the joint's limits)")
                .check(&format!("initial_joints[{i}]"), *q)?;
        }
        for (i, (k, c)) in self.servo_gains.iter().enumerate() {
            SERVO_STIFFNESS.check(&format!("servo_gains[{i}][0]"), *k)?;
            SERVO_DAMPING.check(&format!("servo_gains[{i}][1]"), *c)?;
        }
        SERVO_LEAD.check("servo_lead", self.servo_lead)?;
        check_count("solver_iterations", self.solver_iterations, 1, 16)?;
        check_count("fail_at_pole_touches", self.fail_at_pole_touches, 0, 1000)?;
        self.course.validate()?;
        self.hydraulics.validate()?;
        self.engine.validate()?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn field_of(c: &SimConfig) -> String {
        match c.validate() {
            Ok(()) => panic!("expected an error for {c:?}"),
            Err(e) => e.field().to_string(),
        }
    }

    #[test]
    fn the_default_configuration_is_valid() {
        assert_eq!(SimConfig::default().validate(), Ok(()));
    }

    #[test]
    fn negative_servo_lead_is_refused() {
        let c = SimConfig {
            servo_lead: -0.1,
            ..SimConfig::default()
        };
        let e = c.validate().expect_err("refused");
        assert_eq!(e.field(), "servo_lead");
        let msg = e.to_string();
        assert!(
            msg.contains("-0.1") && msg.contains("[0.001, 0.5] rad"),
            "{msg}"
        );
    }

    #[test]
    fn dt_outside_its_band_is_refused() {
        for dt in [1e-300, 0.0, -1.0 / 60.0, 0.051, f64::NAN, f64::INFINITY] {
            let c = SimConfig {
                dt,
                ..SimConfig::default()
            };
            assert_eq!(field_of(&c), "dt", "dt {dt}");
        }
        for dt in DT_RANGE {
            let c = SimConfig {
                dt,
                max_exercise_time: 10.0,
                ..SimConfig::default()
            };
            assert_eq!(c.validate(), Ok(()), "dt {dt}");
        }
    }

    #[test]
    fn a_config_implying_too_many_steps_is_refused() {
        // 1,800 s at the smallest dt is 18 million steps.
        let c = SimConfig {
            dt: 1e-4,
            ..SimConfig::default()
        };
        let e = c.validate().expect_err("refused");
        assert_eq!(e.field(), "max_exercise_time");
        assert!(e.to_string().contains("18000000 steps"), "{e}");
        let c = SimConfig {
            dt: 1e-4,
            max_exercise_time: 100.0,
            ..SimConfig::default()
        };
        assert_eq!(c.validate(), Ok(()));
        for t in [0.0, -1.0, f64::INFINITY, f64::NAN] {
            let c = SimConfig {
                max_exercise_time: t,
                ..SimConfig::default()
            };
            assert_eq!(field_of(&c), "max_exercise_time", "{t}");
        }
    }

    #[test]
    fn initial_joints_outside_the_joint_limits_are_refused() {
        let d = SimConfig::default();
        for (i, v) in [
            (0, 7.0),
            (0, f64::NAN),
            (1, 1.2),
            (2, -0.5),
            (3, -2.0),
            (3, 1e300),
        ] {
            let mut c = d.clone();
            c.initial_joints[i] = v;
            assert_eq!(field_of(&c), format!("initial_joints[{i}]"), "{v}");
        }
        let mut c = d.clone();
        c.initial_joints = [
            -1.2,
            JOINT_LIMITS[1][1],
            JOINT_LIMITS[2][0],
            JOINT_LIMITS[3][1],
        ];
        assert_eq!(c.validate(), Ok(()));
    }

    #[test]
    fn negative_or_huge_servo_gains_are_refused() {
        let mut c = SimConfig::default();
        c.servo_gains[2] = (-2500.0, 100.0);
        assert_eq!(field_of(&c), "servo_gains[2][0]");
        c.servo_gains[2] = (2500.0, -1.0);
        assert_eq!(field_of(&c), "servo_gains[2][1]");
        c.servo_gains[2] = (1e300, 100.0);
        assert_eq!(field_of(&c), "servo_gains[2][0]");
        c.servo_gains[2] = (2500.0, 0.0);
        assert_eq!(c.validate(), Ok(()));
    }

    #[test]
    fn solver_iterations_are_bounded() {
        for n in [0, 17, usize::MAX] {
            let c = SimConfig {
                solver_iterations: n,
                ..SimConfig::default()
            };
            assert_eq!(field_of(&c), "solver_iterations");
        }
    }

    #[test]
    fn the_pole_touch_limit_is_bounded_and_off_by_default() {
        assert_eq!(SimConfig::default().fail_at_pole_touches, 0);
        let c = SimConfig {
            fail_at_pole_touches: 1001,
            ..SimConfig::default()
        };
        assert_eq!(field_of(&c), "fail_at_pole_touches");
    }

    #[test]
    fn sections_are_validated_from_the_top() {
        let mut c = SimConfig::default();
        c.hydraulics.max_torque[1] = -330_000.0;
        assert_eq!(field_of(&c), "hydraulics.max_torque[1]");
        let mut c = SimConfig::default();
        c.engine.governor_tau = -0.3;
        assert_eq!(field_of(&c), "engine.governor_tau");
        let mut c = SimConfig::default();
        c.course.jitter[0] = -0.05;
        assert_eq!(field_of(&c), "course.jitter[0]");
    }

    #[test]
    fn numbers_print_short() {
        assert_eq!(num(1e-300), "1e-300");
        assert_eq!(num(-0.1), "-0.1");
        assert_eq!(num(2500.0), "2500");
        assert_eq!(num(34.3e6), "3.43e7");
        assert_eq!(num(f64::NAN), "NaN");
    }

    #[test]
    fn domains_print_their_ends_and_unit() {
        assert_eq!(Domain::above(0.0, 1.0, "").to_string(), "in (0, 1]");
        assert_eq!(
            Domain::closed(1e-4, 0.05, "s").to_string(),
            "in [0.0001, 0.05] s"
        );
    }
}
