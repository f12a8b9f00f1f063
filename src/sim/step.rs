//! [`Sim::step`]: one fixed physics step and everything derived from it.

use super::hydraulics::PumpDrive;
use super::infractions::{Infraction, BALL_KNOCK_DISTANCE, ENV_IMPULSE_THRESHOLD, POLE_FALL_TILT};
use super::loads::actuator_torques;
use super::machine::JOINT_LIMITS;
use super::{EndReason, Setpoints, Sim, SimEvent};

/// s per h: `Fuel Consumption Rate Average` is in L/h.
const SECONDS_PER_HOUR: f64 = 3_600.0;

impl Sim {
    /// Advance exactly one `dt` with `setpoints`, and return the output.
    /// After the session has ended, further steps change nothing.
    pub fn step(&mut self, setpoints: &Setpoints) -> &super::StepOutput {
        if self.out.done {
            self.out.events.clear();
            return &self.out;
        }
        let dt = self.config.dt;
        let (u, mut rejected) = setpoints.sanitized();
        if let Some(rpm) = setpoints.engine_speed {
            rejected |= !self.engine.set_setting(&self.config.engine, rpm);
        }
        if rejected {
            self.acc.rejected += 1;
        }

        // Valves and pump.
        let hyd = self.config.hydraulics.clone();
        let hyd = &hyd;
        let drive = PumpDrive {
            flow_ratio: self.engine.flow_ratio(&self.config.engine),
            power_limit: self.engine.power_limit(&self.config.engine),
        };
        let cmd = self.valves.command(hyd, &u, dt, drive);
        let before = self.world.joint_state();
        for i in 0..4 {
            let lead = self.config.servo_lead;
            let (lo, hi) = (JOINT_LIMITS[i][0], JOINT_LIMITS[i][1]);
            let r = self.servo_ref[i] + cmd.speed[i] * dt;
            // `servo_lead` is validated positive, so the band is empty only
            // for a non-finite joint angle, which must not panic the clamp.
            let (band_lo, band_hi) = (before[i].0 - lead, before[i].0 + lead);
            let r = if band_lo <= band_hi {
                r.clamp(band_lo, band_hi)
            } else {
                r
            };
            self.servo_ref[i] = r.clamp(lo, hi);
        }
        self.world
            .drive(&self.servo_ref, &cmd.speed, &self.config.servo_gains);
        self.world.step();

        // Loads, pump, engine.
        let after = self.world.joint_state();
        let speed = after.map(|s| s.1);
        let alpha: [f64; 4] = std::array::from_fn(|i| (speed[i] - self.last_speed[i]) / dt);
        self.last_speed = speed;
        let frames = self.world.arm_frames();
        let torque = actuator_torques(&frames, self.world.link_inertia(), &alpha);
        // An actuator cannot exceed its relief setting.
        let torque: [f64; 4] =
            std::array::from_fn(|i| torque[i].clamp(-hyd.max_torque[i], hyd.max_torque[i]));
        let pump = self.valves.load(hyd, &torque, &speed, drive.flow_ratio);
        let eng = self.engine.step(&self.config.engine, pump.shaft_power, dt);

        let mut events = std::mem::take(&mut self.out.events);
        events.clear();
        self.detect_infractions(dt, &mut events);

        let tip = self.world.tip();
        let mut ex_events = Vec::new();
        self.progress
            .update(&self.course, &[tip.x, tip.y, tip.z], dt, &mut ex_events);
        events.extend(
            ex_events
                .into_iter()
                .map(|event| SimEvent::Exercise { event }),
        );

        // Metrics.
        let spec = &self.config.engine;
        self.acc.fuel_litres += eng.fuel_rate * dt;
        let m = &mut self.out.metrics;
        // The power, torque and speed averages are means over the running
        // time (zero before the key-on time), and a machine whose engine is
        // off is not idling: as Vortex records them. The fuel average is
        // another kind of figure in Vortex: the fuel burnt so far over the
        // whole elapsed time, engine-off seconds included, in L/h (3,600 ×
        // `Fuel Consumption` / `Exercise Time` on every sample of the real
        // sessions, docs/SIMULATOR.md).
        if eng.running {
            let active = u.iter().any(|x| x.abs() >= hyd.dead_band);
            self.acc.idle.update(active, dt);
            m.engine_average_power = self.acc.power.push(eng.power_pct(spec));
            m.engine_torque_average = self.acc.torque.push(eng.torque_pct(spec));
            m.engine_rpm_average = self.acc.rpm.push(eng.rpm_pct(spec));
        }
        let elapsed = (self.out.step + 1) as f64 * dt;
        m.fuel_rate_average = SECONDS_PER_HOUR * self.acc.fuel_litres / elapsed;
        m.current_engine_power = eng.power;
        m.engine_torque = eng.torque;
        m.engine_rpm = eng.rpm;
        m.fuel_consumption = self.acc.fuel_litres;
        self.out.step += 1;
        self.out.time = self.out.step as f64 * dt;
        for (j, t) in self.out.joints.iter_mut().zip(torque) {
            j.torque = t;
        }

        let time_up = self.out.time >= self.config.max_exercise_time - 1e-9;
        let completed = self.progress.complete(&self.course);
        let limit = self.config.fail_at_pole_touches;
        let failed = !completed
            && limit > 0
            && self.infractions.counts[Infraction::PoleTouched as usize] as usize >= limit;
        let done = completed || time_up || failed;
        self.refresh_output();
        // The one scoring path: this step's delta is the rubric stream's.
        let metrics = &self.out.metrics;
        let mut scored = self
            .scoring
            .step(&self.rubric, self.out.time, |k| metrics.get(k));
        if done {
            // The session ends on this step: its last path and time count.
            scored = scored.merge(self.scoring.finish(&self.rubric, self.out.time));
        }
        let m = &mut self.out.metrics;
        m.score_delta = scored.delta;
        m.score = scored.total;
        if done {
            let reason = if completed {
                EndReason::Completed
            } else if failed {
                EndReason::Failed
            } else {
                EndReason::TimeUp
            };
            events.push(SimEvent::Ended { reason });
        }
        self.out.done = done;
        self.out.events = events;
        &self.out
    }

    fn detect_infractions(&mut self, dt: f64, events: &mut Vec<SimEvent>) {
        let contacts = self.world.contacts();
        let inf = &mut self.infractions;
        let mut emit = |kind: Infraction, index: Option<usize>, counts: &mut [u32; 5]| {
            counts[kind as usize] += 1;
            events.push(SimEvent::Infraction {
                infraction: kind,
                index,
            });
        };
        for i in 0..inf.pole_touch.len() {
            let touching = i < 128 && contacts.poles & (1 << i) != 0;
            if inf.pole_touch[i].update(touching, dt) {
                emit(Infraction::PoleTouched, Some(i), &mut inf.counts);
            }
        }
        for i in 0..inf.pole_fell.len() {
            let asleep = self.world.props_asleep(i);
            let was = std::mem::replace(&mut inf.props_asleep[i], asleep);
            let (pole_still, ball_still) = (was.0 && asleep.0, was.1 && asleep.1);
            if !pole_still && !inf.pole_fell[i] && self.world.pole_tilt(i) > POLE_FALL_TILT {
                inf.pole_fell[i] = true;
                emit(Infraction::PoleFell, Some(i), &mut inf.counts);
            }
            let moved = |p: nalgebra::Point3<f64>| (p - self.ball_rest[i]).norm();
            if !ball_still
                && !inf.ball_knocked[i]
                && moved(self.world.ball_position(i)) > BALL_KNOCK_DISTANCE
            {
                inf.ball_knocked[i] = true;
                emit(Infraction::BallKnocked, Some(i), &mut inf.counts);
            }
        }
        if inf.equipment.update(contacts.equipment, dt) {
            emit(Infraction::EquipmentCollision, None, &mut inf.counts);
        }
        inf.environment.update(contacts.ground, dt);
        if inf.environment.active()
            && !inf.environment.counted
            && contacts.ground_impulse > ENV_IMPULSE_THRESHOLD
        {
            inf.environment.counted = true;
            emit(Infraction::EnvironmentCollision, None, &mut inf.counts);
        }
    }

    /// Recompute the derived parts of the output from the current state.
    pub(super) fn refresh_output(&mut self) {
        let tip = self.world.tip();
        self.out.tip = [tip.x, tip.y, tip.z];
        for (j, (angle, speed)) in self.out.joints.iter_mut().zip(self.world.joint_state()) {
            j.angle = angle;
            j.speed = speed;
        }
        self.world.body_poses(&mut self.out.bodies);
        let p = &self.progress;
        let c = &self.infractions.counts;
        let m = &mut self.out.metrics;
        m.poles_touched = f64::from(c[Infraction::PoleTouched as usize]);
        m.poles_fell = f64::from(c[Infraction::PoleFell as usize]);
        m.balls_knocked = f64::from(c[Infraction::BallKnocked as usize]);
        m.equipment_collisions = f64::from(c[Infraction::EquipmentCollision as usize]);
        m.environment_collisions = f64::from(c[Infraction::EnvironmentCollision as usize]);
        m.arc_restarts = f64::from(p.restarts);
        m.goals_met = p.goals_met() as f64;
        m.exercise_time = self.out.time;
        m.current_path_time = p.path_time;
        m.current_path_time_out = p.path_out;
        m.total_time_out = p.total_out;
        // Vortex's average is over the completed paths (total / (goals − 1),
        // 3,561 of the real file's 3,562 rows), 0 before the first goal.
        m.average_time_out = if p.path_scores.is_empty() {
            0.0
        } else {
            p.total_out / p.path_scores.len() as f64
        };
        m.total_path_time = p.completed_path_time + p.path_time;
        m.average_path_time = if p.path_scores.is_empty() {
            0.0
        } else {
            p.completed_path_time / p.path_scores.len() as f64
        };
        m.current_path_score = p.current_path_score();
        m.average_path_score = p.average_path_score();
        m.bucket_angle = self.world.bucket_angle();
        m.bucket_height = tip.z;
        m.idle_count = f64::from(self.acc.idle.count);
        m.idle_time = self.acc.idle.time;
        m.operating_ratio = self.acc.idle.operating_ratio();
        m.setpoints_rejected = self.acc.rejected as f64;
        m.engine_speed_setting = self.engine.setting;
    }
}
