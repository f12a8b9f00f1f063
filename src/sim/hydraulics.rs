//! Hydraulic actuation: joystick setpoints → spool positions → joint speed
//! commands, with a shared, power-limited pump. Pure code, no physics.
//!
//! Model, per function `i` (swing, boom, stick, bucket):
//! - the spool follows the setpoint with a first-order lag `τ_spool`
//!   (0.15 s), with a 5 % dead band at the joystick;
//! - the demanded joint speed is `spool · ω_max,i`, needing oil flow
//!   `Q_i = D_i · |ω|`, where `D_i = τ_max,i / p_relief` is the function's
//!   displacement (m³/rad);
//! - the pump delivers at most `Q_max · n/n_rated` and at most
//!   `P_pump,max / p_pump` (its torque limiter); when the summed demand
//!   exceeds that, every function slows by the same factor, so moving four
//!   functions at once is slower than one: coordination matters;
//! - a load-sensing pump runs at the highest resisting load pressure plus a
//!   margin; functions at lower pressure throttle the difference away in
//!   their valve, which is where an uncoordinated operator wastes power.

use serde::{Deserialize, Serialize};

/// Hydraulic system constants.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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
    /// Load-sensing margin above the highest load pressure, Pa.
    pub ls_margin: f64,
    /// Stand-by pressure of the pump with no function moving, Pa.
    pub standby_pressure: f64,
    /// Stand-by (leakage and pilot) flow, m³/s.
    pub standby_flow: f64,
    /// Pump maximum flow at rated engine speed, m³/s.
    pub max_flow: f64,
    /// Pump input power limit (torque limiter), W.
    pub max_pump_power: f64,
    /// Overall pump efficiency (volumetric × mechanical).
    pub pump_efficiency: f64,
}

impl Default for HydraulicSpec {
    fn default() -> Self {
        Self {
            spool_tau: 0.15,
            dead_band: 0.05,
            max_speed: [1.15, 0.45, 0.60, 1.00],
            max_torque: [75_000.0, 330_000.0, 120_000.0, 45_000.0],
            relief_pressure: 34.3e6,
            ls_margin: 2.0e6,
            standby_pressure: 3.0e6,
            standby_flow: 0.25e-3,
            max_flow: 7.3e-3,
            max_pump_power: 95_000.0,
            pump_efficiency: 0.85,
        }
    }
}

impl HydraulicSpec {
    /// Displacement of function `i`, m³/rad.
    pub fn displacement(&self, i: usize) -> f64 {
        self.max_torque[i] / self.relief_pressure
    }
}

/// Spool state of the four valves (dimensionless, −1…1).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Valves {
    /// Spool positions.
    pub spool: [f64; 4],
    /// Pump pressure of the previous step, Pa (the torque limiter reads it).
    pub pump_pressure: f64,
}

/// Result of one hydraulic step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FlowCommand {
    /// Joint speed commands after flow sharing, rad/s.
    pub speed: [f64; 4],
    /// Fraction of the demanded flow the pump could deliver (0…1].
    pub flow_share: f64,
}

/// Hydraulic load of one step, for the engine.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PumpLoad {
    /// Pump outlet pressure, Pa.
    pub pressure: f64,
    /// Pump flow, m³/s.
    pub flow: f64,
    /// Mechanical power the pump draws from the engine, W.
    pub shaft_power: f64,
    /// Useful actuator power (resisting loads only), W.
    pub actuator_power: f64,
}

impl Valves {
    /// Advance the spools by `dt` toward `setpoints` (already sanitised to
    /// [−1, 1]) and share the pump flow. `speed_ratio` is engine speed over
    /// rated speed.
    pub fn command(
        &mut self,
        spec: &HydraulicSpec,
        setpoints: &[f64; 4],
        dt: f64,
        speed_ratio: f64,
    ) -> FlowCommand {
        let alpha = 1.0 - (-dt / spec.spool_tau).exp();
        let mut demand = [0.0; 4];
        let mut total = 0.0;
        for i in 0..4 {
            let u = setpoints[i];
            let u = if u.abs() < spec.dead_band {
                0.0
            } else {
                (u - spec.dead_band * u.signum()) / (1.0 - spec.dead_band)
            };
            self.spool[i] += (u - self.spool[i]) * alpha;
            demand[i] = self.spool[i] * spec.max_speed[i];
            total += spec.displacement(i) * demand[i].abs();
        }
        let geometric = spec.max_flow * speed_ratio.clamp(0.0, 1.2);
        let pressure = self.pump_pressure.max(spec.standby_pressure);
        let power_limited = spec.max_pump_power * spec.pump_efficiency / pressure;
        let available = geometric.min(power_limited);
        let share = if total > available {
            available / total
        } else {
            1.0
        };
        FlowCommand {
            speed: demand.map(|d| d * share),
            flow_share: share,
        }
    }

    /// Pump load for actuator torques `torque` (N·m, the torque each actuator
    /// applies to its joint) at joint speeds `speed` (rad/s).
    pub fn load(&mut self, spec: &HydraulicSpec, torque: &[f64; 4], speed: &[f64; 4]) -> PumpLoad {
        let mut flow = spec.standby_flow;
        let mut max_p: f64 = 0.0;
        let mut actuator_power = 0.0;
        let mut moving = false;
        for i in 0..4 {
            let q = spec.displacement(i) * speed[i].abs();
            flow += q;
            // Only a load the actuator pushes against needs pump pressure;
            // an overrunning load (boom lowering) is metered out at the
            // back-pressure. Creep below the valve's metering threshold
            // (1 % of full speed, a holding servo's jitter) opens no spool.
            let resisting = (torque[i] * speed[i].signum()).max(0.0);
            if speed[i].abs() > 0.01 * spec.max_speed[i] {
                moving = true;
                let p = (resisting / spec.displacement(i)).min(spec.relief_pressure);
                max_p = max_p.max(p);
                actuator_power += resisting * speed[i].abs();
            }
        }
        let pressure = if moving {
            (max_p + spec.ls_margin).min(spec.relief_pressure)
        } else {
            spec.standby_pressure
        };
        self.pump_pressure = pressure;
        let shaft_power = (pressure * flow / spec.pump_efficiency).min(spec.max_pump_power * 1.05);
        PumpLoad {
            pressure,
            flow,
            shaft_power,
            actuator_power,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spool_lag_is_first_order() {
        let spec = HydraulicSpec::default();
        let mut v = Valves::default();
        let mut t = 0.0;
        while t < spec.spool_tau - 1e-9 {
            v.command(&spec, &[1.0, 0.0, 0.0, 0.0], 1.0 / 600.0, 1.0);
            t += 1.0 / 600.0;
        }
        // After one time constant a first-order lag reaches 1 − 1/e.
        assert!(
            (v.spool[0] - (1.0 - (-1.0f64).exp())).abs() < 0.02,
            "{}",
            v.spool[0]
        );
    }

    #[test]
    fn dead_band_gives_no_motion() {
        let spec = HydraulicSpec::default();
        let mut v = Valves::default();
        for _ in 0..100 {
            let c = v.command(&spec, &[0.04, -0.04, 0.03, 0.0], 1.0 / 60.0, 1.0);
            assert_eq!(c.speed, [0.0; 4]);
        }
    }

    #[test]
    fn pump_limit_slows_every_function_in_proportion() {
        let spec = HydraulicSpec::default();
        let mut v = Valves::default();
        let mut c = FlowCommand::default();
        for _ in 0..120 {
            c = v.command(&spec, &[1.0; 4], 1.0 / 60.0, 1.0);
        }
        assert!(c.flow_share < 1.0);
        for i in 0..4 {
            let ratio = c.speed[i] / spec.max_speed[i];
            assert!((ratio - c.flow_share).abs() < 1e-3, "function {i}: {ratio}");
        }
        // A single function alone gets its full speed.
        let mut v = Valves::default();
        for _ in 0..120 {
            c = v.command(&spec, &[0.0, 0.0, 0.0, 1.0], 1.0 / 60.0, 1.0);
        }
        assert!((c.speed[3] - spec.max_speed[3]).abs() < 1e-3);
    }

    #[test]
    fn overrunning_load_needs_no_pressure() {
        let spec = HydraulicSpec::default();
        let mut v = Valves::default();
        // Boom lowering (negative speed) under gravity (actuator holds up: +torque).
        let l = v.load(&spec, &[0.0, 150_000.0, 0.0, 0.0], &[0.0, -0.3, 0.0, 0.0]);
        assert!((l.pressure - spec.ls_margin).abs() < 1.0);
        // Boom raising against the same load needs the load pressure.
        let l = v.load(&spec, &[0.0, 150_000.0, 0.0, 0.0], &[0.0, 0.3, 0.0, 0.0]);
        assert!(l.pressure > 150_000.0 / spec.displacement(1));
        assert!((l.actuator_power - 45_000.0).abs() < 1.0);
    }
}
