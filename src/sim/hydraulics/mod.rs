//! Hydraulic actuation: joystick setpoints → spool positions → joint speed
//! commands, with a shared, power-limited pump. Pure code, no physics.
//!
//! Model, per function `i` (swing, boom, stick, bucket):
//! - the spool follows the setpoint with a first-order lag `τ_spool`
//!   (0.15 s), with a 5 % dead band at the joystick;
//! - the demanded joint speed is `spool · ω_max,i`, needing oil flow
//!   `Q_i = D_i · |ω|`, where `D_i = τ_max,i / p_relief` is the function's
//!   displacement (m³/rad);
//! - the pump delivers at most `Q_max · n/n_rated` (a lower engine-speed
//!   setting makes every function slower) and at most `P / p_pump`, where
//!   `P` is the lesser of its own torque limiter and the engine's torque
//!   headroom at today's speed; when the summed demand
//!   exceeds that, every function slows by the same factor, so moving four
//!   functions at once is slower than one: coordination matters;
//! - the valves are open-centre with negative flow control: with every
//!   spool in neutral the pump sits at its stand-by flow; as a spool opens
//!   it closes the centre bypass and the pump swings out, reaching its full
//!   flow (at today's engine speed) at `full_flow_stroke`. What the
//!   actuators do not take returns through the centre passage, at no less
//!   than `bypass_pressure` (throttled at the pump's pressure by default;
//!   `centre_return` can pay it at `bypass_pressure` instead). So a working machine draws a load whether it
//!   moves fast or creeps (the real sessions' plateau of ≈ 80 N·m above
//!   no-load at every engine speed), and it works whenever a stick is
//!   deflected: the engine load follows the time spent working, the pace;
//! - the pump runs at the highest resisting load pressure plus the
//!   metering drop `ls_margin`; functions and bypass flow at lower pressure
//!   throttle the difference away, which is where an uncoordinated operator
//!   wastes power.

mod spec;

pub use spec::{pump_speed, CentreReturn, HydraulicSpec, MAX_PUMP_SPEED};

use serde::{Deserialize, Serialize};

/// Spool state of the four valves (dimensionless, −1…1).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Valves {
    /// Spool positions.
    pub spool: [f64; 4],
    /// Pump pressure of the previous step, Pa (the torque limiter reads it).
    pub pump_pressure: f64,
}

/// What the engine offers the pump this step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PumpDrive {
    /// Engine speed over rated speed (0 while the engine is off).
    pub flow_ratio: f64,
    /// Shaft power the engine can give the pump at today's speed, W.
    pub power_limit: f64,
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
    /// [−1, 1]) and share the flow the pump can give with `drive`.
    pub fn command(
        &mut self,
        spec: &HydraulicSpec,
        setpoints: &[f64; 4],
        dt: f64,
        drive: PumpDrive,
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
            // A full spool gets at most the flow the pump makes at today's
            // engine speed: every function is slower at a lower setting.
            demand[i] = self.spool[i] * spec.max_speed[i] * drive.flow_ratio.clamp(0.0, 1.0);
            total += spec.displacement(i) * demand[i].abs();
        }
        let geometric = spec.max_flow * pump_speed(drive.flow_ratio);
        let pressure = self.pump_pressure.max(spec.standby_pressure);
        let power = spec
            .torque_limited_power(drive.flow_ratio)
            .min(drive.power_limit.max(0.0));
        let power_limited = power * spec.pump_efficiency / pressure;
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

    /// Share of its full flow the pump swings out to for today's spools
    /// (0 with every spool in neutral, 1 from `full_flow_stroke` on).
    fn pump_swing(&self, spec: &HydraulicSpec) -> f64 {
        let stroke = self.spool.iter().fold(0.0_f64, |m, s| m.max(s.abs()));
        (stroke / spec.full_flow_stroke).min(1.0)
    }

    /// Pump load for actuator torques `torque` (N·m, the torque each actuator
    /// applies to its joint) at joint speeds `speed` (rad/s), with the
    /// engine at `flow_ratio` of its rated speed (0 while off).
    pub fn load(
        &mut self,
        spec: &HydraulicSpec,
        torque: &[f64; 4],
        speed: &[f64; 4],
        flow_ratio: f64,
    ) -> PumpLoad {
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
        // Open centre: the pump makes what the open spools ask of it, and
        // what the actuators leave returns through the centre passage.
        let swing = self.pump_swing(spec);
        let negative_control = spec.max_flow * pump_speed(flow_ratio) * swing;
        let actuator_flow = flow;
        flow = flow.max(negative_control);
        let pressure = if moving {
            (max_p + spec.ls_margin).clamp(spec.bypass_pressure, spec.relief_pressure)
        } else if swing > 0.0 && flow_ratio > 0.0 {
            // A spool open and nothing moving: the swung-out pump's flow
            // returns through the centre at the bypass pressure. Opening
            // from neutral, the pressure eases from the stand-by
            // regulator's down to it as the pump swings out, not in one
            // step (the real torque shows no jump as a stick is touched).
            spec.bypass_pressure
                .max(spec.standby_pressure * (1.0 - swing))
        } else {
            spec.standby_pressure
        };
        self.pump_pressure = pressure;
        let hydraulic_power = match spec.centre_return {
            CentreReturn::BypassPressure if moving => {
                pressure * actuator_flow
                    + spec.bypass_pressure.min(pressure) * (flow - actuator_flow)
            }
            _ => pressure * flow,
        };
        let shaft_power = (hydraulic_power / spec.pump_efficiency).min(
            spec.torque_limited_power(flow_ratio)
                .max(spec.standby_power())
                * 1.05,
        );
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

    /// An engine at rated speed with more headroom than the pump's limiter.
    const FULL: PumpDrive = PumpDrive {
        flow_ratio: 1.0,
        power_limit: 1e9,
    };

    #[test]
    fn a_slower_engine_gives_slower_functions() {
        let spec = HydraulicSpec::default();
        let speed = |flow_ratio: f64| {
            let mut v = Valves::default();
            let drive = PumpDrive {
                flow_ratio,
                power_limit: 1e9,
            };
            let mut c = FlowCommand::default();
            for _ in 0..120 {
                c = v.command(&spec, &[1.0, 1.0, 1.0, 1.0], 1.0 / 60.0, drive);
            }
            c.speed
        };
        let (fast, slow) = (speed(1.0), speed(1133.0 / 1800.0));
        for i in 0..4 {
            assert!(slow[i] < fast[i], "function {i}: {slow:?} vs {fast:?}");
        }
        assert_eq!(speed(0.0), [0.0; 4], "an engine that is off moves nothing");
    }

    #[test]
    fn the_engine_headroom_limits_the_pump() {
        let spec = HydraulicSpec::default();
        let mut v = Valves {
            pump_pressure: 20e6,
            ..Valves::default()
        };
        let weak = PumpDrive {
            flow_ratio: 1.0,
            power_limit: 10_000.0,
        };
        let c = v.command(&spec, &[1.0; 4], 1.0, weak);
        let flow: f64 = (0..4)
            .map(|i| spec.displacement(i) * c.speed[i].abs())
            .sum();
        assert!(
            flow * 20e6 / spec.pump_efficiency <= 10_000.0 * 1.0001,
            "{flow}"
        );
    }

    #[test]
    fn spool_lag_is_first_order() {
        let spec = HydraulicSpec::default();
        let mut v = Valves::default();
        let mut t = 0.0;
        while t < spec.spool_tau - 1e-9 {
            v.command(&spec, &[1.0, 0.0, 0.0, 0.0], 1.0 / 600.0, FULL);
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
            let c = v.command(&spec, &[0.04, -0.04, 0.03, 0.0], 1.0 / 60.0, FULL);
            assert_eq!(c.speed, [0.0; 4]);
        }
    }

    #[test]
    fn pump_limit_slows_every_function_in_proportion() {
        let spec = HydraulicSpec::default();
        let mut v = Valves::default();
        let mut c = FlowCommand::default();
        for _ in 0..120 {
            c = v.command(&spec, &[1.0; 4], 1.0 / 60.0, FULL);
        }
        assert!(c.flow_share < 1.0);
        for i in 0..4 {
            let ratio = c.speed[i] / spec.max_speed[i];
            assert!((ratio - c.flow_share).abs() < 1e-3, "function {i}: {ratio}");
        }
        // A single function alone gets its full speed.
        let mut v = Valves::default();
        for _ in 0..120 {
            c = v.command(&spec, &[0.0, 0.0, 0.0, 1.0], 1.0 / 60.0, FULL);
        }
        assert!((c.speed[3] - spec.max_speed[3]).abs() < 1e-3);
    }

    /// Shaft power of a pump whose swing function creeps at 2 % of its
    /// speed against no load, with its spool held at `stroke`, at an engine
    /// running at `flow_ratio` of rated speed.
    fn creeping_swing_power(stroke: f64, flow_ratio: f64) -> f64 {
        let spec = HydraulicSpec::default();
        let mut v = Valves {
            spool: [stroke, 0.0, 0.0, 0.0],
            ..Valves::default()
        };
        let creep = [0.02 * spec.max_speed[0], 0.0, 0.0, 0.0];
        v.load(&spec, &[0.0; 4], &creep, flow_ratio).shaft_power
    }

    #[test]
    fn an_open_spool_draws_the_working_plateau_at_every_engine_speed() {
        let spec = HydraulicSpec::default();
        // The open centre: a stick held out makes the pump swing out to
        // its full flow whether the function races or creeps, and what the
        // actuator leaves returns at the bypass pressure.
        for ratio in [1133.0 / 1800.0, 1356.0 / 1800.0, 1.0] {
            let p = creeping_swing_power(spec.full_flow_stroke, ratio);
            let full = spec.bypass_pressure * spec.max_flow * ratio / spec.pump_efficiency;
            assert!((p - full).abs() < 1e-6 * full, "{ratio}: {p} vs {full}");
            // As a torque on the engine shaft (power over speed) the
            // plateau is the same at every setting, as in the real sessions.
            let omega = ratio * 1800.0 * std::f64::consts::TAU / 60.0;
            assert!((p / omega - 82.0).abs() < 3.0, "{ratio}: {} N·m", p / omega);
        }
        // Half the full-flow stroke: half the swing-out.
        let half = creeping_swing_power(0.5 * spec.full_flow_stroke, 1.0);
        let full = creeping_swing_power(spec.full_flow_stroke, 1.0);
        assert!((half / full - 0.5).abs() < 0.05, "{half} vs {full}");
        // Every spool in neutral: the stand-by draw only.
        let mut v = Valves::default();
        let idle = v.load(&spec, &[0.0; 4], &[0.0; 4], 1.0);
        assert_eq!(idle.pressure, spec.standby_pressure);
        let standby = spec.standby_pressure * spec.standby_flow / spec.pump_efficiency;
        assert!((idle.shaft_power - standby).abs() < 1e-9, "{idle:?}");
        // An engine that is off drives no pump.
        assert!(creeping_swing_power(1.0, 0.0) < standby * 1.5);
    }

    #[test]
    fn a_negative_control_centre_charges_the_load_pressure_to_the_actuators_flow_only() {
        let mut spec = HydraulicSpec::default();
        // Boom raising 30 kN·m at 0.1 rad/s with its spool open: the pump
        // makes its full flow, the boom takes a sixth of it.
        let run = |spec: &HydraulicSpec| {
            let mut v = Valves {
                spool: [0.0, 1.0, 0.0, 0.0],
                ..Valves::default()
            };
            v.load(spec, &[0.0, 30_000.0, 0.0, 0.0], &[0.0, 0.1, 0.0, 0.0], 1.0)
        };
        let throttled = run(&spec);
        let whole = throttled.pressure * throttled.flow / spec.pump_efficiency;
        assert!(
            (throttled.shaft_power - whole).abs() < 1e-6 * whole,
            "{throttled:?}"
        );
        spec.centre_return = CentreReturn::BypassPressure;
        let negative = run(&spec);
        assert_eq!(throttled.pressure, negative.pressure);
        assert_eq!(throttled.flow, negative.flow);
        let actuator_flow = spec.standby_flow + spec.displacement(1) * 0.1;
        let expected = (negative.pressure * actuator_flow
            + spec.bypass_pressure * (negative.flow - actuator_flow))
            / spec.pump_efficiency;
        assert!(
            (negative.shaft_power - expected).abs() < 1e-6 * expected,
            "{negative:?}"
        );
        assert!(
            negative.shaft_power < 0.5 * throttled.shaft_power,
            "{negative:?} vs {throttled:?}"
        );
        // Nothing moving: the two agree (the surplus is the whole flow).
        let idle = |spec: &HydraulicSpec| {
            let mut v = Valves {
                spool: [0.5, 0.0, 0.0, 0.0],
                ..Valves::default()
            };
            v.load(spec, &[0.0; 4], &[0.0; 4], 1.0).shaft_power
        };
        let negative_idle = idle(&spec);
        spec.centre_return = CentreReturn::LoadPressure;
        assert_eq!(negative_idle, idle(&spec));
    }

    #[test]
    fn overrunning_load_needs_no_pressure() {
        let spec = HydraulicSpec::default();
        let mut v = Valves::default();
        // Boom lowering (negative speed) under gravity (actuator holds up: +torque).
        let l = v.load(
            &spec,
            &[0.0, 150_000.0, 0.0, 0.0],
            &[0.0, -0.3, 0.0, 0.0],
            1.0,
        );
        // Only the metering drop or the centre passage, whichever is higher.
        let floor = spec.ls_margin.max(spec.bypass_pressure);
        assert!((l.pressure - floor).abs() < 1.0, "{l:?}");
        // Boom raising against the same load needs the load pressure.
        let l = v.load(
            &spec,
            &[0.0, 150_000.0, 0.0, 0.0],
            &[0.0, 0.3, 0.0, 0.0],
            1.0,
        );
        assert!(l.pressure > 150_000.0 / spec.displacement(1));
        assert!((l.actuator_power - 45_000.0).abs() < 1.0);
    }
}
