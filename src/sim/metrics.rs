//! Per-step metrics, named exactly as Vortex names them
//! (`metric_names.csv` of the Vortex exports), plus three of excaval's own.
//!
//! Units: counters are counts; times in s; `Current Engine Power` in W,
//! `Engine Torque` in N·m, `Engine RPM (%)` in rpm (despite the name, as in
//! Vortex); the `… Average` engine metrics are running means over the session
//! in % of the engine maximum; `Fuel Consumption` in litres; `Bucket Angle`
//! in rad from horizontal (pivot → teeth, positive up); `Bucket Height` in m
//! of the teeth above ground; `Current trainee score at that time` is the
//! running rubric total (0 best … −100).

use serde::{Serialize, Serializer};

macro_rules! metrics {
    ($($field:ident => $name:literal),* $(,)?) => {
        /// Every metric of one step, by Vortex name.
        #[derive(Debug, Clone, Default, PartialEq)]
        pub struct Metrics {
            $(#[doc = $name] pub $field: f64,)*
        }

        impl Metrics {
            /// Metric names in column order.
            pub const NAMES: &'static [&'static str] = &[$($name),*];

            /// Values in the order of [`Metrics::NAMES`].
            pub fn values(&self) -> Vec<f64> {
                vec![$(self.$field),*]
            }

            /// Value of the metric called `name`.
            pub fn get(&self, name: &str) -> Option<f64> {
                match name {
                    $($name => Some(self.$field),)*
                    _ => None,
                }
            }

            /// Set the metric called `name`; false when there is none.
            pub fn set(&mut self, name: &str, value: f64) -> bool {
                match name {
                    $($name => self.$field = value,)*
                    _ => return false,
                }
                true
            }
        }
    };
}

metrics! {
    poles_touched => "Number of poles touched",
    poles_fell => "Number of poles that fell over",
    balls_knocked => "Number of tennis balls knocked over by operator",
    equipment_collisions => "Number of equipment collisions",
    environment_collisions => "Collisions with environment",
    arc_restarts => "Number of times user had to restart an arc",
    goals_met => "Exercise Number of goals met",
    exercise_time => "Exercise Time",
    current_path_time => "Current path time",
    current_path_time_out => "Current path time out of range",
    total_time_out => "Total time out of path",
    average_time_out => "Average time out of path range",
    total_path_time => "Total path time",
    average_path_time => "Average time per path",
    current_path_score => "Current path score",
    average_path_score => "Average score per path",
    engine_average_power => "Engine Average Power",
    current_engine_power => "Current Engine Power",
    engine_torque => "Engine Torque",
    engine_torque_average => "Engine Torque Average",
    fuel_rate_average => "Fuel Consumption Rate Average",
    fuel_consumption => "Fuel Consumption",
    engine_rpm => "Engine RPM (%)",
    engine_rpm_average => "Engine RPM Average",
    bucket_angle => "Bucket Angle",
    bucket_height => "Bucket Height",
    idle_count => "Number of times machine was left idling",
    idle_time => "Total time machine was left idling",
    operating_ratio => "Ratio of time that operator runs equipment vs idle time",
    score => "Current trainee score at that time",
    score_delta => "Score delta",
    setpoints_rejected => "Setpoints rejected",
    engine_speed_setting => "Engine speed setting",
}

/// The infraction counters and the arc-restart counter, by Vortex name, in
/// the order reports show them.
pub const INFRACTION_COUNTERS: [&str; 6] = [
    "Number of poles touched",
    "Number of poles that fell over",
    "Number of tennis balls knocked over by operator",
    "Number of equipment collisions",
    "Collisions with environment",
    "Number of times user had to restart an arc",
];

impl Metrics {
    /// Every metric by Vortex name, each in its own unit (what a stored
    /// summary holds).
    pub fn by_name(&self) -> std::collections::BTreeMap<String, f64> {
        Self::NAMES
            .iter()
            .zip(self.values())
            .map(|(k, v)| ((*k).to_string(), v))
            .collect()
    }
}

impl Serialize for Metrics {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let values = self.values();
        let mut map = s.serialize_map(Some(values.len()))?;
        for (k, v) in Self::NAMES.iter().zip(values) {
            map.serialize_entry(k, &v)?;
        }
        map.end()
    }
}

impl<'de> serde::Deserialize<'de> for Metrics {
    /// From an object of metric name → value; unknown names are ignored,
    /// missing ones are 0.
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let map = std::collections::HashMap::<String, f64>::deserialize(d)?;
        let mut m = Metrics::default();
        for (k, v) in map {
            m.set(&k, v);
        }
        Ok(m)
    }
}

/// A running mean.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RunningMean {
    sum: f64,
    n: u64,
}

impl RunningMean {
    /// Add one sample and return the new mean.
    pub fn push(&mut self, x: f64) -> f64 {
        self.sum += x;
        self.n += 1;
        self.mean()
    }
    /// The mean so far (0 before any sample).
    pub fn mean(&self) -> f64 {
        if self.n == 0 {
            0.0
        } else {
            self.sum / self.n as f64
        }
    }
}

/// Idle detection, as Vortex counts it: the machine is left idling when
/// every setpoint stays inside the dead band for [`IdleTracker::THRESHOLD`]
/// with the engine running; idle time is the quiet time past that
/// threshold (the real counters rise to 1 ten seconds into a quiet stretch
/// after the key-on, and the time from 0 on from there).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct IdleTracker {
    quiet: f64,
    /// Idle episodes so far.
    pub count: u32,
    /// Idle time so far, s.
    pub time: f64,
    /// Running time so far (every update), s: what the operating ratio is
    /// a share of.
    #[serde(default)]
    pub running: f64,
}

impl IdleTracker {
    /// Idle threshold, s.
    pub const THRESHOLD: f64 = 10.0;

    /// Advance by `dt` of running time with the operator `active` or not.
    pub fn update(&mut self, active: bool, dt: f64) {
        self.running += dt;
        if active {
            self.quiet = 0.0;
            return;
        }
        let before = self.quiet;
        self.quiet += dt;
        if before < Self::THRESHOLD && self.quiet >= Self::THRESHOLD {
            self.count += 1;
            self.time += self.quiet - Self::THRESHOLD;
        } else if before >= Self::THRESHOLD {
            self.time += dt;
        }
    }

    /// `Ratio of time that operator runs equipment vs idle time`, %: the
    /// running time not idle, as a share of the running time (0 before the
    /// engine runs).
    pub fn operating_ratio(&self) -> f64 {
        if self.running > 0.0 {
            100.0 * (self.running - self.time).max(0.0) / self.running
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_lookup_works() {
        let mut seen = std::collections::HashSet::new();
        assert!(Metrics::NAMES.iter().all(|n| seen.insert(*n)));
        let m = Metrics {
            goals_met: 3.0,
            ..Metrics::default()
        };
        assert_eq!(m.get("Exercise Number of goals met"), Some(3.0));
        assert_eq!(m.get("nope"), None);
    }

    #[test]
    fn idle_counts_episodes_not_steps_and_only_the_time_past_the_threshold() {
        let mut t = IdleTracker::default();
        // 12 s quiet: one episode, 2 s of idle time (Vortex's counters).
        for _ in 0..(12 * 60) {
            t.update(false, 1.0 / 60.0);
        }
        t.update(true, 1.0 / 60.0);
        assert_eq!(t.count, 1);
        assert!((t.time - 2.0).abs() < 0.05, "{}", t.time);
        // 9 s quiet: under the threshold, nothing.
        for _ in 0..(9 * 60) {
            t.update(false, 1.0 / 60.0);
        }
        assert_eq!(t.count, 1);
        assert!((t.time - 2.0).abs() < 0.05, "{}", t.time);
        // The operating ratio is a share of the running time.
        let running = 21.0 + 1.0 / 60.0;
        assert!((t.running - running).abs() < 1e-9);
        let want = 100.0 * (running - t.time) / running;
        assert!((t.operating_ratio() - want).abs() < 1e-9);
        assert_eq!(IdleTracker::default().operating_ratio(), 0.0);
    }
}
