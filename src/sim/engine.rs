//! The diesel engine of a Vortex excavator: an engine-speed dial, an
//! isochronous governor, a key-on start, and the fuel map. Pure code, no
//! physics engine.
//!
//! Every constant is calibrated to what real Vortex Arc Swipe sessions record
//! (`docs/SIMULATOR.md`, Engine, has the side-by-side table and the command
//! that measures each relation):
//! - the operator sets the engine speed on a dial with detents
//!   ([`EngineSpec::speed_settings`], 1,133 … 1,800 rpm, 222 rpm apart); the
//!   governor holds it (isochronous: the data's speed stays within ±1 % from
//!   no load to 890 N·m);
//! - `Engine Torque` is the gross torque: the no-load torque (friction, fan,
//!   accessories: 190 N·m, which with the pump's stand-by draw reads the
//!   data's 195 N·m floor) plus the pump's `P_pump / ω` plus the governor's
//!   accelerating torque `J · dω/dt`, at most [`EngineSpec::peak_torque`];
//! - `Current Engine Power` = torque × ω, exactly, as in the data;
//! - fuel rate (L/s) is a Willans line whose intercept grows with speed:
//!   `a · n + b · n² + k · P` (n in 1,000 rpm, P in W);
//! - the engine is off until the key-on time ([`EngineSpec::start_delay`]),
//!   then runs up to the dial setting on its torque limit, as the data's
//!   first running seconds do;
//! - percentages: power over 161 kW, torque over 895 N·m and speed over
//!   2,000 rpm (the bases the data's averages imply); the fuel average is
//!   not a percentage but L/h over the elapsed time (`super::step`).

use serde::{Deserialize, Serialize};

use super::config::{num, ConfigError, Domain};

/// rpm → rad/s.
const RPM_TO_RAD_S: f64 = std::f64::consts::TAU / 60.0;

/// Engine constants. In a configuration file any field may be omitted (it
/// keeps its default) and an unknown field is an error.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EngineSpec {
    /// The engine-speed dial's detents, rpm, strictly ascending. The top one
    /// is the rated speed, at which the pump delivers its maximum flow.
    pub speed_settings: Vec<f64>,
    /// The dial's setting at the start of a session, rpm (one of
    /// `speed_settings`).
    pub default_setting: f64,
    /// Torque ceiling, and the torque that reads as 100 % in
    /// `Engine Torque Average`, N·m.
    pub peak_torque: f64,
    /// Power that reads as 100 % in `Engine Average Power`, W.
    pub power_reference: f64,
    /// Speed that reads as 100 % in `Engine RPM Average`, rpm.
    pub max_rpm: f64,
    /// Torque the running engine needs with no hydraulic load (friction,
    /// fan, alternator), N·m.
    pub no_load_torque: f64,
    /// Rotating inertia of the engine and pump, kg·m².
    pub inertia: f64,
    /// Governor time constant: how fast it closes a speed error below the
    /// torque limit, s.
    pub governor_tau: f64,
    /// Key-on time after the session starts, s; the engine is off before.
    pub start_delay: f64,
    /// Fuel rate's speed-linear intercept, L/s per 1,000 rpm.
    pub idle_fuel_linear: f64,
    /// Fuel rate's speed-quadratic intercept, L/s per (1,000 rpm)².
    pub idle_fuel_quadratic: f64,
    /// Marginal fuel rate per watt of engine power, L/s per W.
    pub fuel_per_power: f64,
}

impl Default for EngineSpec {
    fn default() -> Self {
        Self {
            speed_settings: vec![1_133.0, 1_356.0, 1_578.0, 1_800.0],
            default_setting: 1_800.0,
            peak_torque: 895.0,
            power_reference: 161_000.0,
            max_rpm: 2_000.0,
            no_load_torque: 189.5,
            inertia: 4.0,
            governor_tau: 0.25,
            start_delay: 2.0,
            idle_fuel_linear: 0.2015e-3,
            idle_fuel_quadratic: 0.1828e-3,
            fuel_per_power: 0.0226e-6,
        }
    }
}

impl EngineSpec {
    /// Check every field against its domain (`docs/SIMULATOR.md`,
    /// Configuration); fields are named `engine.<field>`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        Domain::closed(100.0, 1e4, "rpm").check("engine.max_rpm", self.max_rpm)?;
        let dial = "engine.speed_settings";
        if self.speed_settings.is_empty() || self.speed_settings.len() > 16 {
            return Err(ConfigError::invalid(
                dial,
                format!("{} detents", self.speed_settings.len()),
                "the dial needs 1 … 16 detents",
            ));
        }
        Domain::closed(300.0, self.max_rpm, "rpm (and ≤ max_rpm)")
            .check_each(dial, &self.speed_settings)?;
        if let Some(w) = self.speed_settings.windows(2).find(|w| w[1] <= w[0]) {
            return Err(ConfigError::invalid(
                dial,
                num(w[1]),
                format!("detents must ascend strictly (after {})", num(w[0])),
            ));
        }
        if !self
            .speed_settings
            .iter()
            .any(|s| (s - self.default_setting).abs() < 0.5)
        {
            return Err(ConfigError::invalid(
                "engine.default_setting",
                num(self.default_setting),
                "must be one of engine.speed_settings",
            ));
        }
        Domain::closed(10.0, 1e5, "N·m").check("engine.peak_torque", self.peak_torque)?;
        Domain::closed(1e3, 1e7, "W").check("engine.power_reference", self.power_reference)?;
        // Below the ceiling, or the engine could never accelerate.
        Domain::closed(0.0, 0.9 * self.peak_torque, "N·m (and ≤ 0.9 · peak_torque)")
            .check("engine.no_load_torque", self.no_load_torque)?;
        Domain::closed(0.01, 1e3, "kg·m²").check("engine.inertia", self.inertia)?;
        Domain::closed(1e-3, 100.0, "s").check("engine.governor_tau", self.governor_tau)?;
        Domain::closed(0.0, 3600.0, "s").check("engine.start_delay", self.start_delay)?;
        let fuel = Domain::closed(0.0, 1.0, "L/s per 1,000 rpm (or its square)");
        fuel.check("engine.idle_fuel_linear", self.idle_fuel_linear)?;
        fuel.check("engine.idle_fuel_quadratic", self.idle_fuel_quadratic)?;
        Domain::closed(0.0, 1e-3, "L/s per W")
            .check("engine.fuel_per_power", self.fuel_per_power)?;
        Ok(())
    }

    /// The rated speed: the dial's top detent, rpm.
    pub fn rated_rpm(&self) -> f64 {
        self.speed_settings
            .last()
            .copied()
            .unwrap_or(self.default_setting)
    }

    /// The detent nearest to `rpm`; `None` for a non-finite value.
    pub fn nearest_setting(&self, rpm: f64) -> Option<f64> {
        if !rpm.is_finite() {
            return None;
        }
        self.speed_settings
            .iter()
            .copied()
            .min_by(|a, b| (a - rpm).abs().total_cmp(&(b - rpm).abs()))
    }
}

/// Instantaneous engine outputs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct EngineOutput {
    /// Whether the engine runs (false before the key-on time).
    pub running: bool,
    /// The dial's setting, rpm.
    pub setting: f64,
    /// Engine speed, rpm.
    pub rpm: f64,
    /// Gross torque, N·m.
    pub torque: f64,
    /// Power, torque × ω, W.
    pub power: f64,
    /// Fuel rate, L/s.
    pub fuel_rate: f64,
}

/// Engine state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Engine {
    /// Current speed, rpm.
    pub rpm: f64,
    /// The dial's setting, rpm.
    pub setting: f64,
    /// Whether the engine runs.
    pub running: bool,
    /// Time since the session started, s (for the key-on time).
    clock: f64,
}

impl Engine {
    /// An engine that is off, its dial at the default setting.
    pub fn new(spec: &EngineSpec) -> Self {
        Self {
            rpm: 0.0,
            setting: spec.default_setting,
            running: false,
            clock: 0.0,
        }
    }

    /// Turn the dial to the detent nearest `rpm`; false (and no change) for
    /// a non-finite value.
    pub fn set_setting(&mut self, spec: &EngineSpec, rpm: f64) -> bool {
        match spec.nearest_setting(rpm) {
            Some(s) => {
                self.setting = s;
                true
            }
            None => false,
        }
    }

    /// Engine speed over rated speed: the pump's flow scales with it.
    pub fn flow_ratio(&self, spec: &EngineSpec) -> f64 {
        self.rpm / spec.rated_rpm()
    }

    /// The most torque the pump may take (its anti-stall control), N·m: the
    /// engine's headroom above no load, scaled down below the setting (to
    /// a quarter at a standstill) so that a running-up or lugging engine
    /// always keeps torque to accelerate — without it a trainee holding the
    /// sticks through the start pins the engine at its ceiling a few
    /// hundred rpm above zero.
    pub fn pump_torque_limit(&self, spec: &EngineSpec) -> f64 {
        let headroom = (spec.peak_torque - spec.no_load_torque).max(0.0);
        headroom * (self.rpm / self.setting.max(1.0)).clamp(0.25, 1.0)
    }

    /// Shaft power the pump may draw at today's speed, W
    /// ([`Engine::pump_torque_limit`] × ω).
    pub fn power_limit(&self, spec: &EngineSpec) -> f64 {
        self.pump_torque_limit(spec) * self.rpm * RPM_TO_RAD_S
    }

    /// Advance by `dt` with the pump drawing `pump_power` W.
    pub fn step(&mut self, spec: &EngineSpec, pump_power: f64, dt: f64) -> EngineOutput {
        self.clock += dt;
        if !self.running && self.clock + 1e-9 >= spec.start_delay {
            self.running = true;
        }
        if !self.running {
            return EngineOutput {
                setting: self.setting,
                ..EngineOutput::default()
            };
        }
        let omega = self.rpm * RPM_TO_RAD_S;
        // The pump's torque; below 20 rad/s (a cranking engine) its stand-by
        // draw would otherwise read as an unbounded torque.
        let load = (pump_power / omega.max(20.0)).min(self.pump_torque_limit(spec));
        let resisting = spec.no_load_torque + load;
        let target = self.setting * RPM_TO_RAD_S;
        let error = target - omega;
        let torque =
            (resisting + spec.inertia * error / spec.governor_tau).clamp(0.0, spec.peak_torque);
        let next = omega + (torque - resisting) / spec.inertia * dt;
        // The governor cuts or adds fuel at the setting: a step never
        // carries the speed past it (a light rotor or a governor faster than
        // the step would otherwise overshoot and ring).
        let omega = if (omega - target) * (next - target) < 0.0 {
            target
        } else {
            next.max(0.0)
        };
        self.rpm = omega / RPM_TO_RAD_S;
        let power = torque * omega;
        let n = self.rpm / 1_000.0;
        let fuel_rate = spec.idle_fuel_linear * n
            + spec.idle_fuel_quadratic * n * n
            + spec.fuel_per_power * power;
        EngineOutput {
            running: true,
            setting: self.setting,
            rpm: self.rpm,
            torque,
            power,
            fuel_rate,
        }
    }
}

impl EngineOutput {
    /// Power, % of the power reference.
    pub fn power_pct(&self, spec: &EngineSpec) -> f64 {
        100.0 * self.power / spec.power_reference
    }
    /// Gross torque, % of peak.
    pub fn torque_pct(&self, spec: &EngineSpec) -> f64 {
        100.0 * self.torque / spec.peak_torque
    }
    /// Speed, % of maximum.
    pub fn rpm_pct(&self, spec: &EngineSpec) -> f64 {
        100.0 * self.rpm / spec.max_rpm
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An edit of the defaults and the field its error must name.
    type Case = (fn(&mut EngineSpec), &'static str);

    const DT: f64 = 1.0 / 60.0;
    /// The pump's stand-by draw with no function moving (3 MPa × 0.25 L/s
    /// over 0.85), W.
    const STANDBY: f64 = 3.0e6 * 0.25e-3 / 0.85;

    #[test]
    fn the_default_spec_is_valid() {
        assert_eq!(EngineSpec::default().validate(), Ok(()));
    }

    #[test]
    fn out_of_domain_fields_are_named() {
        let d = EngineSpec::default();
        let cases: [Case; 15] = [
            (|s| s.speed_settings.clear(), "engine.speed_settings"),
            (
                |s| s.speed_settings = vec![1800.0; 17],
                "engine.speed_settings",
            ),
            (|s| s.speed_settings[1] = 5000.0, "engine.speed_settings[1]"),
            (|s| s.speed_settings[2] = 1000.0, "engine.speed_settings"),
            (|s| s.default_setting = 1700.0, "engine.default_setting"),
            (|s| s.peak_torque = 0.0, "engine.peak_torque"),
            (|s| s.power_reference = -1.0, "engine.power_reference"),
            (|s| s.max_rpm = f64::NAN, "engine.max_rpm"),
            (|s| s.no_load_torque = 850.0, "engine.no_load_torque"),
            (|s| s.inertia = 0.0, "engine.inertia"),
            (|s| s.governor_tau = -0.25, "engine.governor_tau"),
            (|s| s.start_delay = -1.0, "engine.start_delay"),
            (|s| s.idle_fuel_linear = -1e-4, "engine.idle_fuel_linear"),
            (
                |s| s.idle_fuel_quadratic = f64::INFINITY,
                "engine.idle_fuel_quadratic",
            ),
            (|s| s.fuel_per_power = 1.0, "engine.fuel_per_power"),
        ];
        for (edit, field) in cases {
            let mut s = d.clone();
            edit(&mut s);
            let e = s.validate().expect_err("refused");
            assert_eq!(e.field(), field, "{e}");
        }
    }

    #[test]
    fn a_partial_section_keeps_the_other_defaults() {
        let s: EngineSpec = serde_json::from_str(r#"{"start_delay": 5}"#).expect("partial");
        assert_eq!(
            s,
            EngineSpec {
                start_delay: 5.0,
                ..EngineSpec::default()
            }
        );
    }

    #[test]
    fn an_unknown_field_is_refused() {
        let e = serde_json::from_str::<EngineSpec>(r#"{"rated_kw": 110}"#).expect_err("refused");
        assert!(e.to_string().contains("unknown field `rated_kw`"), "{e}");
    }

    /// Run `seconds` at the given setting and pump draw; every output.
    fn run(spec: &EngineSpec, setting: f64, pump: f64, seconds: f64) -> Vec<EngineOutput> {
        let mut e = Engine::new(spec);
        assert!(e.set_setting(spec, setting));
        (0..(seconds / DT).round() as usize)
            .map(|_| e.step(spec, pump, DT))
            .collect()
    }

    #[test]
    fn the_engine_is_off_until_the_key_on_time() {
        let spec = EngineSpec::default();
        let out = run(&spec, 1800.0, STANDBY, 4.0);
        let off = (spec.start_delay / DT).round() as usize - 1;
        assert!(out[..off]
            .iter()
            .all(|o| !o.running && o.rpm == 0.0 && o.power == 0.0));
        assert!(out[..off]
            .iter()
            .all(|o| o.fuel_rate == 0.0 && o.torque == 0.0));
        assert!(out[off].running, "runs from the key-on time");
    }

    #[test]
    fn power_is_torque_times_omega_at_every_step() {
        let spec = EngineSpec::default();
        for o in run(&spec, 1356.0, 30_000.0, 8.0) {
            let omega = o.rpm * std::f64::consts::TAU / 60.0;
            assert!(
                (o.power - o.torque * omega).abs() <= 1e-9 * o.power.max(1.0),
                "{o:?}"
            );
        }
    }

    #[test]
    fn no_load_torque_reads_the_data_floor_at_every_setting() {
        let spec = EngineSpec::default();
        for &setting in &spec.speed_settings {
            let o = *run(&spec, setting, STANDBY, 12.0).last().expect("ran");
            assert!((194.0..199.0).contains(&o.torque), "{setting}: {o:?}");
            // Isochronous: the governor holds the setting.
            assert!((o.rpm - setting).abs() < 0.01 * setting, "{setting}: {o:?}");
        }
    }

    #[test]
    fn the_governor_holds_the_setting_under_load() {
        let spec = EngineSpec::default();
        let o = *run(&spec, 1800.0, 80_000.0, 12.0).last().expect("ran");
        assert!((o.rpm - 1800.0).abs() < 18.0, "{o:?}");
        assert!(o.torque > 600.0, "{o:?}");
    }

    #[test]
    fn the_start_runs_up_on_the_torque_limit_and_settles() {
        let spec = EngineSpec::default();
        let out = run(&spec, 1800.0, STANDBY, 8.0);
        let on = out.iter().position(|o| o.running).expect("started");
        assert_eq!(out[on].torque, spec.peak_torque, "runs up at the ceiling");
        let settled = out[on..]
            .iter()
            .position(|o| (o.rpm - 1800.0).abs() < 36.0)
            .expect("reaches the setting");
        // 1.5 … 3 s from key-on to within 2 %, as the data's starts take.
        let t = settled as f64 * DT;
        assert!((1.0..3.0).contains(&t), "settled after {t} s");
    }

    #[test]
    fn a_lower_setting_burns_less_fuel_for_the_same_work() {
        let spec = EngineSpec::default();
        let fuel = |s: f64| run(&spec, s, 20_000.0, 12.0).last().expect("ran").fuel_rate;
        let mut last = 0.0;
        for &s in &spec.speed_settings {
            let f = fuel(s);
            assert!(f > last, "{s}: {f} after {last}");
            last = f;
        }
    }

    #[test]
    fn the_dial_snaps_to_its_detents_and_refuses_non_finite() {
        let spec = EngineSpec::default();
        let mut e = Engine::new(&spec);
        assert_eq!(e.setting, spec.default_setting);
        assert!(e.set_setting(&spec, 1200.0));
        assert_eq!(e.setting, 1133.0);
        assert!(e.set_setting(&spec, 9_000.0));
        assert_eq!(e.setting, 1800.0);
        assert!(!e.set_setting(&spec, f64::NAN));
        assert_eq!(e.setting, 1800.0);
    }

    #[test]
    fn pump_flow_and_power_limit_scale_with_engine_speed() {
        let spec = EngineSpec::default();
        let mut e = Engine::new(&spec);
        assert_eq!(
            e.flow_ratio(&spec),
            0.0,
            "an engine that is off pumps nothing"
        );
        e.rpm = 900.0;
        assert!((e.flow_ratio(&spec) - 0.5).abs() < 1e-12);
        e.rpm = 1800.0;
        let full = e.power_limit(&spec);
        let headroom = spec.peak_torque - spec.no_load_torque;
        assert!((full - headroom * 1800.0 * RPM_TO_RAD_S).abs() < 1e-6);
        e.rpm = 900.0;
        assert!(
            e.power_limit(&spec) < full / 2.0,
            "the anti-stall control backs off"
        );
    }

    #[test]
    fn a_pump_at_full_demand_through_the_start_does_not_stall_the_engine() {
        let spec = EngineSpec::default();
        let out = run(&spec, 1800.0, 200_000.0, 8.0);
        let o = out.last().expect("ran");
        assert!(o.rpm > 1700.0, "{o:?}");
    }
}
