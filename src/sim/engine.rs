//! Diesel engine loaded by the hydraulic pump: governor droop, friction,
//! Willans-line fuel rate. Pure code, no physics.
//!
//! Constants are those of a 20-t excavator engine (≈ 110 kW at 2,000 rpm,
//! ≈ 650 N·m peak). Calibration, documented in `docs/SIMULATOR.md` (Engine):
//! - speed: an all-speed governor with droop, `n = n_hi − k_droop · T`, reached
//!   through a first-order lag of 0.3 s (rotating inertia and governor);
//! - torque (`Engine Torque`) is the gross indicated torque:
//!   friction `T_f(n) = 60 + 0.02·n` N·m plus the brake load `P_brake / ω`;
//! - power (`Current Engine Power`) is brake power: pump shaft power plus
//!   accessories (cooling fan, alternator: 5 kW);
//! - fuel rate: Willans line, `ṁ = ṁ_0 (n/n_hi)² + P_brake / (η · LHV)`, with
//!   marginal efficiency η = 0.40 and LHV = 42.8 MJ/kg (221 g/kWh at rated);
//! - percentages: power over rated power, torque over peak torque, rpm over
//!   maximum rpm, and fuel rate over 35.7 g/s (128.5 kg/h), the normalisation
//!   implied by the published Vortex averages (fuel % ≈ 0.9 + 0.18 · power %).

use serde::{Deserialize, Serialize};

use super::config::{num, ConfigError, Domain};

/// Engine constants. In a configuration file any field may be omitted (it
/// keeps its default) and an unknown field is an error.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EngineSpec {
    /// Rated brake power, W.
    pub rated_power: f64,
    /// Peak torque, N·m.
    pub peak_torque: f64,
    /// High-idle (no-load governed) speed, rpm.
    pub high_idle_rpm: f64,
    /// Rated speed, rpm.
    pub rated_rpm: f64,
    /// Maximum speed used for `Engine RPM Average` (%), rpm.
    pub max_rpm: f64,
    /// Governor droop, rpm per N·m of gross torque.
    pub droop_rpm_per_nm: f64,
    /// Speed time constant, s.
    pub speed_tau: f64,
    /// Friction torque at zero speed, N·m.
    pub friction_base: f64,
    /// Friction torque growth, N·m per rpm.
    pub friction_per_rpm: f64,
    /// Accessory load (fan, alternator, pilot pump), W.
    pub accessory_power: f64,
    /// Fuel at zero brake load and high idle, kg/s.
    pub idle_fuel: f64,
    /// Marginal (Willans) efficiency.
    pub marginal_efficiency: f64,
    /// Fuel lower heating value, J/kg.
    pub fuel_lhv: f64,
    /// Fuel density, kg/L (for litres in `Fuel Consumption`).
    pub fuel_density: f64,
    /// Fuel rate that reads as 100 % (`Fuel Consumption Rate Average`), kg/s.
    pub fuel_rate_reference: f64,
}

impl Default for EngineSpec {
    fn default() -> Self {
        Self {
            rated_power: 110_000.0,
            peak_torque: 650.0,
            high_idle_rpm: 1_900.0,
            rated_rpm: 2_000.0,
            max_rpm: 2_000.0,
            droop_rpm_per_nm: 0.45,
            speed_tau: 0.3,
            friction_base: 60.0,
            friction_per_rpm: 0.02,
            accessory_power: 5_000.0,
            idle_fuel: 0.33e-3,
            marginal_efficiency: 0.40,
            fuel_lhv: 42.8e6,
            fuel_density: 0.835,
            fuel_rate_reference: 35.7e-3,
        }
    }
}

impl EngineSpec {
    /// Check every field against its domain (`docs/SIMULATOR.md`,
    /// Configuration); fields are named `engine.<field>`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let rpm = Domain::closed(100.0, 1e4, "rpm");
        Domain::closed(1e3, 1e7, "W").check("engine.rated_power", self.rated_power)?;
        Domain::closed(10.0, 1e6, "N·m").check("engine.peak_torque", self.peak_torque)?;
        rpm.check("engine.high_idle_rpm", self.high_idle_rpm)?;
        rpm.check("engine.rated_rpm", self.rated_rpm)?;
        rpm.check("engine.max_rpm", self.max_rpm)?;
        Domain::closed(0.0, 100.0, "rpm/(N·m)")
            .check("engine.droop_rpm_per_nm", self.droop_rpm_per_nm)?;
        // The governed speed at peak torque must stay above zero.
        if self.droop_rpm_per_nm * self.peak_torque >= self.high_idle_rpm {
            return Err(ConfigError::invalid(
                "engine.droop_rpm_per_nm",
                num(self.droop_rpm_per_nm),
                format!(
                    "droop × peak_torque must stay below high_idle_rpm ({} rpm), \
                     or the governed speed falls to zero",
                    num(self.high_idle_rpm)
                ),
            ));
        }
        Domain::closed(1e-3, 100.0, "s").check("engine.speed_tau", self.speed_tau)?;
        Domain::closed(0.0, 1e5, "N·m").check("engine.friction_base", self.friction_base)?;
        Domain::closed(0.0, 100.0, "N·m/rpm")
            .check("engine.friction_per_rpm", self.friction_per_rpm)?;
        Domain::closed(0.0, 1e6, "W").check("engine.accessory_power", self.accessory_power)?;
        Domain::closed(0.0, 1.0, "kg/s").check("engine.idle_fuel", self.idle_fuel)?;
        Domain::closed(0.01, 1.0, "")
            .check("engine.marginal_efficiency", self.marginal_efficiency)?;
        Domain::closed(1e6, 1e9, "J/kg").check("engine.fuel_lhv", self.fuel_lhv)?;
        Domain::closed(0.1, 10.0, "kg/L").check("engine.fuel_density", self.fuel_density)?;
        Domain::closed(1e-4, 10.0, "kg/s")
            .check("engine.fuel_rate_reference", self.fuel_rate_reference)?;
        Ok(())
    }
}

/// Instantaneous engine outputs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct EngineOutput {
    /// Engine speed, rpm.
    pub rpm: f64,
    /// Gross torque, N·m.
    pub torque: f64,
    /// Brake power, W.
    pub power: f64,
    /// Fuel rate, kg/s.
    pub fuel_rate: f64,
}

/// Engine state: its speed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Engine {
    /// Current speed, rpm.
    pub rpm: f64,
}

impl Engine {
    /// An engine running at high idle.
    pub fn new(spec: &EngineSpec) -> Self {
        Self {
            rpm: spec.high_idle_rpm,
        }
    }

    /// Engine speed over rated speed.
    pub fn speed_ratio(&self, spec: &EngineSpec) -> f64 {
        self.rpm / spec.rated_rpm
    }

    /// Advance by `dt` with the pump drawing `pump_power` W.
    pub fn step(&mut self, spec: &EngineSpec, pump_power: f64, dt: f64) -> EngineOutput {
        let omega = (self.rpm * std::f64::consts::TAU / 60.0).max(1.0);
        let power = (pump_power + spec.accessory_power).min(spec.rated_power * 1.05);
        let friction = spec.friction_base + spec.friction_per_rpm * self.rpm;
        let torque = (friction + power / omega).min(spec.peak_torque);
        let target = spec.high_idle_rpm - spec.droop_rpm_per_nm * torque;
        self.rpm += (target - self.rpm) * (1.0 - (-dt / spec.speed_tau).exp());
        let n_ratio = self.rpm / spec.high_idle_rpm;
        let fuel_rate =
            spec.idle_fuel * n_ratio * n_ratio + power / (spec.marginal_efficiency * spec.fuel_lhv);
        EngineOutput {
            rpm: self.rpm,
            torque,
            power,
            fuel_rate,
        }
    }
}

impl EngineOutput {
    /// Brake power, % of rated.
    pub fn power_pct(&self, spec: &EngineSpec) -> f64 {
        100.0 * self.power / spec.rated_power
    }
    /// Gross torque, % of peak.
    pub fn torque_pct(&self, spec: &EngineSpec) -> f64 {
        100.0 * self.torque / spec.peak_torque
    }
    /// Fuel rate, % of the reference rate.
    pub fn fuel_pct(&self, spec: &EngineSpec) -> f64 {
        100.0 * self.fuel_rate / spec.fuel_rate_reference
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

    #[test]
    fn the_default_spec_is_valid() {
        assert_eq!(EngineSpec::default().validate(), Ok(()));
    }

    #[test]
    fn out_of_domain_fields_are_named() {
        let d = EngineSpec::default();
        let cases: [Case; 16] = [
            (|s| s.rated_power = -110e3, "engine.rated_power"),
            (|s| s.peak_torque = 0.0, "engine.peak_torque"),
            (|s| s.high_idle_rpm = f64::NAN, "engine.high_idle_rpm"),
            (|s| s.rated_rpm = 0.0, "engine.rated_rpm"),
            (|s| s.max_rpm = 1e300, "engine.max_rpm"),
            (|s| s.droop_rpm_per_nm = -0.45, "engine.droop_rpm_per_nm"),
            (|s| s.droop_rpm_per_nm = 3.0, "engine.droop_rpm_per_nm"),
            (|s| s.speed_tau = -0.3, "engine.speed_tau"),
            (|s| s.friction_base = -60.0, "engine.friction_base"),
            (|s| s.friction_per_rpm = -0.02, "engine.friction_per_rpm"),
            (|s| s.accessory_power = -5e3, "engine.accessory_power"),
            (|s| s.idle_fuel = -1e-3, "engine.idle_fuel"),
            (
                |s| s.marginal_efficiency = 0.0,
                "engine.marginal_efficiency",
            ),
            (|s| s.fuel_lhv = f64::INFINITY, "engine.fuel_lhv"),
            (|s| s.fuel_density = 0.0, "engine.fuel_density"),
            (
                |s| s.fuel_rate_reference = -35.7e-3,
                "engine.fuel_rate_reference",
            ),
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
        let s: EngineSpec = serde_json::from_str(r#"{"rated_power": 90000}"#).expect("partial");
        assert_eq!(
            s,
            EngineSpec {
                rated_power: 90_000.0,
                ..EngineSpec::default()
            }
        );
    }

    #[test]
    fn an_unknown_field_is_refused() {
        let e = serde_json::from_str::<EngineSpec>(r#"{"rated_kw": 110}"#).expect_err("refused");
        assert!(e.to_string().contains("unknown field `rated_kw`"), "{e}");
    }

    fn settle(spec: &EngineSpec, pump: f64) -> EngineOutput {
        let mut e = Engine::new(spec);
        let mut out = EngineOutput::default();
        for _ in 0..600 {
            out = e.step(spec, pump, 1.0 / 60.0);
        }
        out
    }

    #[test]
    fn idle_is_light() {
        let spec = EngineSpec::default();
        let o = settle(&spec, 900.0);
        assert!(o.power_pct(&spec) < 8.0);
        assert!(o.torque_pct(&spec) < 22.0);
        assert!(o.rpm > 1_800.0);
    }

    #[test]
    fn rated_load_is_near_rated() {
        let spec = EngineSpec::default();
        let o = settle(&spec, 95_000.0);
        assert!(o.power_pct(&spec) > 85.0);
        assert!(o.torque_pct(&spec) > 70.0);
        // Droop: loaded engine runs slower.
        assert!(o.rpm < spec.high_idle_rpm - 150.0);
        // 221 g/kWh class BSFC at rated.
        let bsfc = o.fuel_rate * 3.6e9 / o.power;
        assert!((200.0..260.0).contains(&bsfc), "bsfc {bsfc}");
    }

    #[test]
    fn fuel_rises_with_load() {
        let spec = EngineSpec::default();
        let a = settle(&spec, 10_000.0);
        let b = settle(&spec, 40_000.0);
        assert!(b.fuel_rate > a.fuel_rate);
    }
}
