//! The hydraulic system's constants (`HydraulicSpec`), their defaults and
//! domains, and the pump's speed scaling: what a configuration file sets.
//! Where each constant comes from: docs/SIMULATOR.md, Hydraulics.

use serde::{Deserialize, Serialize};

use crate::sim::config::{ConfigError, Domain};

/// Hydraulic system constants. In a configuration file any field may be
/// omitted (it keeps its default) and an unknown field is an error.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HydraulicSpec {
    /// Spool time constant, s.
    pub spool_tau: f64,
    /// Joystick dead band, fraction of full stroke.
    pub dead_band: f64,
    /// Maximum joint speed per function, rad/s.
    pub max_speed: [f64; 4],
    /// Maximum actuator torque per function (relief setting), N·m.
    pub max_torque: [f64; 4],
    /// Relief pressure, Pa.
    pub relief_pressure: f64,
    /// Metering drop: the pump runs this far above the highest resisting
    /// load pressure while a function pushes a load, Pa.
    pub ls_margin: f64,
    /// Stand-by pressure of the pump with no function moving, Pa.
    pub standby_pressure: f64,
    /// Stand-by (leakage and pilot) flow, m³/s.
    pub standby_flow: f64,
    /// Pump maximum flow at rated engine speed (the dial's top detent), m³/s.
    pub max_flow: f64,
    /// Pump input power limit at rated engine speed (its regulator limits
    /// torque: the power limit scales with engine speed), W.
    pub max_pump_power: f64,
    /// Overall pump efficiency (volumetric × mechanical).
    pub pump_efficiency: f64,
    /// Spool stroke (after the dead band) at which the centre bypass is
    /// closed enough for the pump to reach its full flow (0…1].
    pub full_flow_stroke: f64,
    /// Pressure of the centre passage at the pump's flow, Pa: the least
    /// pressure the pump runs at while a spool is open.
    pub bypass_pressure: f64,
    /// At what pressure the flow the actuators leave returns through the
    /// centre while a function works (`docs/SIMULATOR.md`, Hydraulics).
    pub centre_return: CentreReturn,
}

/// Where the pump's surplus over the actuators' flow is throttled while a
/// function moves: it sets how much of the pump's full flow a working
/// machine pays for at the load's pressure.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CentreReturn {
    /// At the pump's pressure (the highest resisting load plus the
    /// metering drop): an open centre throttles the surplus over the
    /// partly closed centre gap. The default.
    #[default]
    LoadPressure,
    /// At the bypass pressure: the negative-control limit, where the pump
    /// stays swung out only while oil reaches the foot orifice at low
    /// pressure, so the actuators' flow alone is paid at the load's
    /// pressure (tried in session 22, not the default: docs/SIMULATOR.md).
    BypassPressure,
}

impl Default for HydraulicSpec {
    fn default() -> Self {
        Self {
            spool_tau: 0.15,
            dead_band: 0.05,
            max_speed: [1.15, 0.45, 0.60, 1.00],
            max_torque: [75_000.0, 330_000.0, 120_000.0, 45_000.0],
            relief_pressure: 34.3e6,
            ls_margin: 1.5e6,
            standby_pressure: 3.0e6,
            standby_flow: 0.25e-3,
            max_flow: 7.3e-3,
            max_pump_power: 45_000.0,
            pump_efficiency: 0.8,
            full_flow_stroke: 0.35,
            bypass_pressure: 1.7e6,
            centre_return: CentreReturn::LoadPressure,
        }
    }
}

/// Most pump speed over rated the model honours: a governor overshoot past
/// the top setting stays inside it (the default `engine.max_rpm`, 2,000
/// rpm, is 1.11 × the rated 1,800).
pub const MAX_PUMP_SPEED: f64 = 1.2;

/// The pump's speed over rated for an engine at `flow_ratio` of rated
/// speed, held to [0, [`MAX_PUMP_SPEED`]]: the pump's flow and its
/// regulator's power limit scale with it.
pub fn pump_speed(flow_ratio: f64) -> f64 {
    flow_ratio.clamp(0.0, MAX_PUMP_SPEED)
}

impl HydraulicSpec {
    /// Check every field against its domain (`docs/SIMULATOR.md`,
    /// Configuration); fields are named `hydraulics.<field>`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        Domain::closed(1e-3, 10.0, "s").check("hydraulics.spool_tau", self.spool_tau)?;
        // A dead band of the full stroke would divide by zero.
        Domain::closed(0.0, 0.5, "of full stroke").check("hydraulics.dead_band", self.dead_band)?;
        Domain::closed(0.01, 10.0, "rad/s").check_each("hydraulics.max_speed", &self.max_speed)?;
        Domain::closed(10.0, 1e7, "N·m").check_each("hydraulics.max_torque", &self.max_torque)?;
        Domain::closed(1e5, 1e9, "Pa").check("hydraulics.relief_pressure", self.relief_pressure)?;
        Domain::closed(0.0, 1e8, "Pa").check("hydraulics.ls_margin", self.ls_margin)?;
        // The pump never idles above its relief valve.
        Domain::closed(
            1e4,
            self.relief_pressure.min(1e8),
            "Pa (and ≤ relief_pressure)",
        )
        .check("hydraulics.standby_pressure", self.standby_pressure)?;
        Domain::closed(0.0, 0.1, "m³/s").check("hydraulics.standby_flow", self.standby_flow)?;
        Domain::closed(1e-6, 1.0, "m³/s").check("hydraulics.max_flow", self.max_flow)?;
        Domain::closed(100.0, 1e7, "W").check("hydraulics.max_pump_power", self.max_pump_power)?;
        Domain::closed(0.01, 1.0, "").check("hydraulics.pump_efficiency", self.pump_efficiency)?;
        Domain::closed(0.01, 1.0, "of full stroke")
            .check("hydraulics.full_flow_stroke", self.full_flow_stroke)?;
        Domain::closed(
            0.0,
            self.relief_pressure.min(1e8),
            "Pa (and ≤ relief_pressure)",
        )
        .check("hydraulics.bypass_pressure", self.bypass_pressure)?;
        Ok(())
    }

    /// The most shaft power the pump's regulator lets it draw with the
    /// engine at `flow_ratio` of rated speed ([`pump_speed`]), W: the regulator limits
    /// pressure × displacement, a torque, so the power falls with the
    /// engine speed (real sessions: working peaks of ≈ 250 N·m above
    /// no-load at 1,800 rpm and at 1,133 alike).
    pub fn torque_limited_power(&self, flow_ratio: f64) -> f64 {
        self.max_pump_power * pump_speed(flow_ratio)
    }

    /// Shaft power of the pump at stand-by, W.
    pub fn standby_power(&self) -> f64 {
        self.standby_pressure * self.standby_flow / self.pump_efficiency
    }

    /// Displacement of function `i`, m³/rad.
    pub fn displacement(&self, i: usize) -> f64 {
        self.max_torque[i] / self.relief_pressure
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An edit of the defaults and the field its error must name.
    type Case = (fn(&mut HydraulicSpec), &'static str);

    fn field_of(spec: &HydraulicSpec) -> String {
        spec.validate().expect_err("refused").field().to_string()
    }

    #[test]
    fn the_default_spec_is_valid() {
        assert_eq!(HydraulicSpec::default().validate(), Ok(()));
    }

    #[test]
    fn negative_max_torque_is_refused() {
        let mut spec = HydraulicSpec::default();
        spec.max_torque[2] = -120_000.0;
        let e = spec.validate().expect_err("refused");
        assert_eq!(e.field(), "hydraulics.max_torque[2]");
        assert!(e.to_string().contains("-120000"), "{e}");
    }

    #[test]
    fn out_of_domain_fields_are_named() {
        let d = HydraulicSpec::default();
        let cases: [Case; 14] = [
            (|s| s.spool_tau = 0.0, "hydraulics.spool_tau"),
            (|s| s.dead_band = 1.0, "hydraulics.dead_band"),
            (|s| s.max_speed[0] = -1.15, "hydraulics.max_speed[0]"),
            (|s| s.max_torque[3] = f64::NAN, "hydraulics.max_torque[3]"),
            (
                |s| s.relief_pressure = -34.3e6,
                "hydraulics.relief_pressure",
            ),
            (|s| s.ls_margin = -1.0, "hydraulics.ls_margin"),
            (|s| s.standby_pressure = 0.0, "hydraulics.standby_pressure"),
            (|s| s.standby_pressure = 40e6, "hydraulics.standby_pressure"),
            (|s| s.standby_flow = -1e-3, "hydraulics.standby_flow"),
            (|s| s.max_flow = 0.0, "hydraulics.max_flow"),
            (
                |s| s.max_pump_power = f64::INFINITY,
                "hydraulics.max_pump_power",
            ),
            (|s| s.pump_efficiency = 1.5, "hydraulics.pump_efficiency"),
            (|s| s.full_flow_stroke = 0.0, "hydraulics.full_flow_stroke"),
            (|s| s.bypass_pressure = 40e6, "hydraulics.bypass_pressure"),
        ];
        for (edit, field) in cases {
            let mut s = d.clone();
            edit(&mut s);
            assert_eq!(field_of(&s), field);
        }
    }

    #[test]
    fn a_partial_section_keeps_the_other_defaults() {
        let s: HydraulicSpec = serde_json::from_str(r#"{"max_flow": 5e-3}"#).expect("partial");
        assert_eq!(
            s,
            HydraulicSpec {
                max_flow: 5e-3,
                ..HydraulicSpec::default()
            }
        );
    }

    #[test]
    fn an_unknown_field_is_refused() {
        let e =
            serde_json::from_str::<HydraulicSpec>(r#"{"max_flow_lpm": 440}"#).expect_err("refused");
        assert!(
            e.to_string().contains("unknown field `max_flow_lpm`"),
            "{e}"
        );
    }

    #[test]
    fn the_centre_return_is_read_from_a_configuration() {
        let s: HydraulicSpec =
            serde_json::from_str(r#"{"centre_return": "bypass_pressure"}"#).expect("parsed");
        assert_eq!(s.centre_return, CentreReturn::BypassPressure);
        assert!(serde_json::from_str::<HydraulicSpec>(r#"{"centre_return": "ideal"}"#).is_err());
    }
}
