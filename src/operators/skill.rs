//! Skill profiles: the documented parameters of a scripted operator, the
//! named profiles, a scalar skill index, and seeded draws of a population
//! between a novice and an expert.
//!
//! Each parameter means one thing a driving instructor would name; they are
//! varied independently in a population (each with its own jitter), so a
//! novice can be late but careful, or quick but clumsy.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// How an operator moves the sticks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ControlLaw {
    /// Command proportional to the joint error, with feed-forward.
    Proportional,
    /// Full stroke toward the target or nothing (the paper's
    /// task-reward-only policy).
    BangBang,
}

/// The parameters of a scripted operator. Units are in each field's doc;
/// "stroke" is the joystick range, 1 = full deflection.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SkillProfile {
    /// Reaction delay: the operator acts on what the machine looked like
    /// this long ago, s.
    pub reaction_delay: f64,
    /// Hand noise added to every command: standard deviation, stroke.
    pub noise_amplitude: f64,
    /// Hand noise bandwidth (corner frequency of the noise process), Hz.
    pub noise_bandwidth: f64,
    /// Feedback gain relative to a calibrated operator: above 1 overshoots,
    /// below 1 hesitates.
    pub gain: f64,
    /// Command smoothing: time constant of the low-pass on the sticks, s
    /// (0: none).
    pub smoothing: f64,
    /// Coordination in [0, 1]: 1 moves every function together, 0 only the
    /// one furthest from its target at a time.
    pub coordination: f64,
    /// Safety margin: clearance kept over the pole tops when moving between
    /// arcs, m, above a 0.5 m minimum (negative values cut into the balls).
    pub safety_margin: f64,
    /// Attention lapses per second of driving.
    pub lapse_rate: f64,
    /// Mean length of a lapse, s (exponentially distributed); what a lapse
    /// does is in [`super::ScriptedOperator`].
    pub lapse_duration: f64,
    /// Preferred bucket speed along the path at the economy setting
    /// ([`super::PACE_REFERENCE_SETTING`]), m/s; at another dial setting the
    /// operator moves faster or slower in proportion to the pump flow
    /// (`ScriptedOperator`'s pace).
    pub speed: f64,
    /// Largest command used, stroke.
    pub stroke_limit: f64,
    /// How the sticks are moved.
    pub control: ControlLaw,
    /// The engine-speed dial setting this operator drives at, rpm: a habit
    /// of its own, not a skill (real experts run at 1,133 rpm and at
    /// 1,800).
    pub engine_speed: f64,
    /// Hesitation before the first stick input, s after the engine has run
    /// up: real trainees sit 3–7 s after the key-on before they move, the
    /// slowest 13–15 s (long enough for Vortex's idle counter, which starts
    /// at 10 s).
    pub start_hesitation: f64,
    /// How far the operator misjudges where each arc lies: the standard
    /// deviation of one radial error per arc, as a fraction of the arc's
    /// radius (0: the gates' radii exactly). A fresh error is drawn each
    /// time the arc is planned (the start, every restart), so a novice
    /// sweeps an arc a little inside or outside its gates and strikes a
    /// pole or misses the gate — the bursts of touches, falls and restarts
    /// of real novices' first minutes. Absent in a stored profile: 0.
    #[serde(default)]
    pub misjudgement: f64,
}

/// The named profiles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Style {
    /// An expert: smooth, coordinated and careful (the population's expert
    /// end, at the real expert's pace).
    Smooth,
    /// Bang-bang at full stroke and high speed: fast but hard on the engine.
    Aggressive,
    /// A typical first-week trainee: late, jerky and clumsy.
    Novice,
}

crate::choices::named_choices!(Style {
    Smooth => "smooth",
    Aggressive => "aggressive",
    Novice => "novice",
});

impl Style {
    /// The profile of this style.
    pub fn profile(self) -> SkillProfile {
        match self {
            Style::Smooth => SkillProfile::expert(),
            Style::Aggressive => SkillProfile {
                speed: 2.5,
                stroke_limit: 1.0,
                smoothing: 0.0,
                control: ControlLaw::BangBang,
                engine_speed: TOP_SETTING,
                ..SkillProfile::expert()
            },
            // The novice end judging the arcs exactly (as the scorer's
            // training population draws it, `PopulationConfig::
            // scorer_training`), so `--operator novice` drives as it always
            // has and the tests and tables that read it stay comparable;
            // the default population's novices misjudge.
            Style::Novice => SkillProfile {
                misjudgement: 0.0,
                ..SkillProfile::novice()
            },
        }
    }
}

impl SkillProfile {
    /// The expert end of the population (the `smooth` operator).
    pub fn expert() -> Self {
        Self {
            reaction_delay: 0.0,
            noise_amplitude: 0.0,
            noise_bandwidth: 1.0,
            gain: 1.0,
            smoothing: 0.25,
            coordination: 1.0,
            safety_margin: 1.0,
            lapse_rate: 0.0,
            lapse_duration: 0.0,
            // The real expert's pace at the real expert's dial: on the
            // course of ten paths 0.25 m/s at 1,133 rpm takes 253–262 s
            // (the real session: 264 s); at 1,800 rpm the same hands move
            // 1.59 times as fast (the real 1,800-rpm expert: 193 s).
            speed: 0.25,
            stroke_limit: 0.85,
            control: ControlLaw::Proportional,
            // The economy setting (the paper's expert ran at 1,133 rpm),
            // where a profile's `speed` is the bucket's speed.
            engine_speed: super::PACE_REFERENCE_SETTING,
            start_hesitation: 3.0,
            misjudgement: 0.0,
        }
    }

    /// The novice end of the population.
    pub fn novice() -> Self {
        Self {
            reaction_delay: 0.45,
            noise_amplitude: 0.03,
            noise_bandwidth: 2.0,
            gain: 0.6,
            smoothing: 0.0,
            coordination: 0.2,
            safety_margin: -0.3,
            lapse_rate: 0.05,
            lapse_duration: 1.2,
            // 0.06 m/s at the novice's own dial (the top setting), where
            // the named novice was calibrated.
            speed: 0.06 * super::PACE_REFERENCE_SETTING / TOP_SETTING,
            stroke_limit: 0.45,
            control: ControlLaw::Proportional,
            // The dial as the machine starts: a first-week trainee leaves it.
            engine_speed: TOP_SETTING,
            start_hesitation: 12.0,
            // One arc in three planned a metre or more off at a 7 m
            // radius: the size of error session 19 measured to bring the
            // population's touches, falls and sessions inside the real
            // ranges (docs/SIMULATOR.md "Arc-radius misjudgement").
            misjudgement: 0.15,
        }
    }

    /// Check every field is finite and in its range.
    pub fn validate(&self) -> Result<(), String> {
        let checks: [(&str, f64, f64, f64); 14] = [
            ("reaction_delay", self.reaction_delay, 0.0, 2.0),
            ("noise_amplitude", self.noise_amplitude, 0.0, 1.0),
            ("noise_bandwidth", self.noise_bandwidth, 0.01, 30.0),
            ("gain", self.gain, 0.05, 10.0),
            ("smoothing", self.smoothing, 0.0, 5.0),
            ("coordination", self.coordination, 0.0, 1.0),
            ("safety_margin", self.safety_margin, -0.5, 3.0),
            ("lapse_rate", self.lapse_rate, 0.0, 5.0),
            ("lapse_duration", self.lapse_duration, 0.0, 10.0),
            ("speed", self.speed, 0.02, 5.0),
            ("stroke_limit", self.stroke_limit, 0.05, 1.0),
            ("engine_speed", self.engine_speed, 300.0, 1e4),
            ("start_hesitation", self.start_hesitation, 0.0, 120.0),
            ("misjudgement", self.misjudgement, 0.0, 0.5),
        ];
        for (name, v, lo, hi) in checks {
            if !(lo..=hi).contains(&v) {
                return Err(format!("{name} = {v} is outside [{lo}, {hi}]"));
            }
        }
        Ok(())
    }

    /// The scalar skill index in [0, 1], higher is better: the mean over the
    /// skill parameters of where each lies between the novice (0) and the
    /// expert (1) profile, clamped. Computed from the parameters alone, so it
    /// applies to any profile. Speed and stroke are left out: they are
    /// preferences, not skill (the aggressive operator is fast and precise).
    pub fn skill_index(&self) -> f64 {
        let (e, n) = (Self::expert(), Self::novice());
        let pos = |v: f64, nov: f64, exp: f64| ((v - nov) / (exp - nov)).clamp(0.0, 1.0);
        let parts = [
            pos(self.reaction_delay, n.reaction_delay, e.reaction_delay),
            pos(self.noise_amplitude, n.noise_amplitude, e.noise_amplitude),
            pos(self.gain.ln().abs(), n.gain.ln().abs(), 0.0),
            pos(self.coordination, n.coordination, e.coordination),
            pos(self.safety_margin, n.safety_margin, e.safety_margin),
            pos(self.lapse_rate, n.lapse_rate, e.lapse_rate),
            pos(self.smoothing, n.smoothing, e.smoothing),
            pos(self.misjudgement, n.misjudgement, e.misjudgement),
        ];
        parts.iter().sum::<f64>() / parts.len() as f64
    }

    /// One operator of a population: the latent skill `s` in [0, 1] places
    /// every parameter between novice (0) and expert (1); each parameter
    /// then gets its own seeded jitter, so profiles of equal `s` differ.
    pub fn at_skill(s: f64, rng: &mut ChaCha8Rng) -> Self {
        let s = s.clamp(0.0, 1.0);
        let (e, n) = (Self::expert(), Self::novice());
        let mut jitter =
            |v: f64, spread: f64| v + JITTER * spread * (rng.random::<f64>() * 2.0 - 1.0);
        let lerp = |a: f64, b: f64| a + (b - a) * s;
        // Care is learnt last: lapses and the margin over the poles reach
        // the expert's only near the top of the scale (quadratically), so an
        // operator halfway there drives well but still slips now and then —
        // the rubric falls gradually with skill instead of at a cliff.
        let care = |a: f64, b: f64| a + (b - a) * s * s;
        Self {
            reaction_delay: jitter(lerp(n.reaction_delay, e.reaction_delay), 0.05).max(0.0),
            noise_amplitude: jitter(lerp(n.noise_amplitude, e.noise_amplitude), 0.04).max(0.0),
            noise_bandwidth: jitter(lerp(n.noise_bandwidth, 1.0), 0.3).max(0.1),
            gain: jitter(lerp(n.gain, e.gain), 0.1).max(0.3),
            smoothing: jitter(lerp(n.smoothing, e.smoothing), 0.03).max(0.0),
            coordination: jitter(lerp(n.coordination, e.coordination), 0.08).clamp(0.0, 1.0),
            safety_margin: jitter(care(n.safety_margin, e.safety_margin), 0.1).clamp(-0.5, 3.0),
            lapse_rate: jitter(care(n.lapse_rate, BEST_LAPSE_RATE), 0.005).max(0.0),
            lapse_duration: jitter(lerp(n.lapse_duration, 0.4), 0.2).max(0.0),
            speed: (n.speed * (e.speed / n.speed).powf(s) * jitter(1.0, 0.2)).max(0.02),
            stroke_limit: jitter(lerp(n.stroke_limit, e.stroke_limit), 0.05).clamp(0.3, 1.0),
            control: ControlLaw::Proportional,
            // Its own per-session jitter comes with each session
            // (`population::HESITATION_RANGE`).
            start_hesitation: lerp(n.start_hesitation, e.start_hesitation),
            engine_speed: dial_habit(rng.random::<f64>()),
            // No jitter of its own: the profile stream is shared by every
            // operator of a population, and a new draw here would change
            // every later operator's other parameters.
            misjudgement: lerp(n.misjudgement, e.misjudgement),
        }
    }
}

/// The top of the default engine-speed dial, rpm (where a session starts).
pub const TOP_SETTING: f64 = 1_800.0;

/// The dial habits of a population: (setting in rpm, share of operators).
/// Half leave the dial where the machine starts it; the others turn it to
/// any lower detent alike. A habit, drawn apart from skill: principle, not a
/// fit (the eight shared real sessions run five at 1,800, two at 1,356, one
/// at 1,133).
pub const DIAL_HABITS: [(f64, f64); 4] = [
    (1_133.0, 1.0 / 6.0),
    (1_356.0, 1.0 / 6.0),
    (1_578.0, 1.0 / 6.0),
    (TOP_SETTING, 0.5),
];

/// The dial setting of the habit at quantile `u` in [0, 1).
pub fn dial_habit(u: f64) -> f64 {
    let mut acc = 0.0;
    for (rpm, share) in DIAL_HABITS {
        acc += share;
        if u < acc {
            return rpm;
        }
    }
    TOP_SETTING
}

/// Lapse rate of the best operator a population draws, 1/s. Even experts
/// have an off moment now and then (the real Vortex experts scored −17 and
/// −25, not 0), and the safety model can only learn what an expert's
/// infractions look like if some experts have a few.
pub const BEST_LAPSE_RATE: f64 = 0.035;

/// Scale of each parameter's own jitter around the value its latent skill
/// gives (1: the spreads written in [`SkillProfile::at_skill`]).
pub const JITTER: f64 = 0.5;

/// Exponent on the stratified latent skill of a population (> 1: more
/// novices than experts).
pub const SKILL_SKEW: f64 = 1.35;

/// A seeded population of `n` operator profiles. The latent skills are
/// stratified over [0, 1] (one per `1/n` band, jittered inside it, then
/// raised to [`SKILL_SKEW`]) so every population spans novice to expert; returned in operator order.
/// Each operator's [`SkillProfile::misjudgement`] is scaled by
/// `misjudgement` (1: as [`SkillProfile::at_skill`] gives it; 0: none),
/// which draws nothing, so every other parameter is the same at any scale.
pub fn draw_profiles(n: usize, seed: u64, misjudgement: f64) -> Vec<SkillProfile> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|i| {
            let band = (i as f64 + rng.random::<f64>()) / n.max(1) as f64;
            // Skewed toward novices, as a trainee population is: with the
            // default profiles about one operator in five is an expert
            // (the paper's 7 of 40).
            let s = band.powf(SKILL_SKEW);
            let mut profile = SkillProfile::at_skill(s, &mut rng);
            profile.misjudgement *= misjudgement;
            profile
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn named_profiles_are_valid_and_ordered_by_skill() {
        for s in [Style::Smooth, Style::Aggressive, Style::Novice] {
            if let Err(e) = s.profile().validate() {
                panic!("{}: {e}", s.name());
            }
        }
        assert_eq!(SkillProfile::expert().skill_index(), 1.0);
        assert_eq!(SkillProfile::novice().skill_index(), 0.0);
    }

    #[test]
    fn dial_habits_cover_every_detent_and_leave_half_at_the_top() {
        let total: f64 = DIAL_HABITS.iter().map(|h| h.1).sum();
        assert!((total - 1.0).abs() < 1e-12);
        let detents = crate::sim::engine::EngineSpec::default().speed_settings;
        for (rpm, _) in DIAL_HABITS {
            assert!(detents.contains(&rpm), "{rpm} is a detent");
        }
        assert_eq!(dial_habit(0.0), 1_133.0);
        assert_eq!(dial_habit(0.49), 1_578.0);
        assert_eq!(dial_habit(0.51), TOP_SETTING);
        assert_eq!(dial_habit(0.999_999), TOP_SETTING);
        // A population draws habits apart from skill: every detent occurs.
        let drawn: Vec<f64> = draw_profiles(40, 7, 1.0)
            .iter()
            .map(|p| p.engine_speed)
            .collect();
        for rpm in detents {
            assert!(drawn.contains(&rpm), "{rpm} drawn");
        }
    }

    #[test]
    fn population_is_seeded_and_spans_the_skill_range() {
        let a = draw_profiles(40, 7, 1.0);
        assert_eq!(a, draw_profiles(40, 7, 1.0));
        assert_ne!(a, draw_profiles(40, 8, 1.0));
        for p in &a {
            p.validate().expect("valid");
        }
        let idx: Vec<f64> = a.iter().map(SkillProfile::skill_index).collect();
        let lo = idx.iter().cloned().fold(1.0, f64::min);
        let hi = idx.iter().cloned().fold(0.0, f64::max);
        // The best operators still lapse now and then (`BEST_LAPSE_RATE`),
        // so the top of a population is a little below the flawless 1.
        assert!(lo < 0.15 && hi > 0.8, "{lo} … {hi}");
    }

    #[test]
    fn misjudgement_runs_from_the_novices_to_none_at_the_expert_end_without_a_draw() {
        let (e, n) = (SkillProfile::expert(), SkillProfile::novice());
        assert_eq!(e.misjudgement, 0.0);
        assert!(n.misjudgement > 0.0);
        for s in [0.0, 0.3, 1.0] {
            // Two generators in the same state: the draws the profile makes
            // do not depend on its misjudgement (it takes none of its own).
            let mut a = ChaCha8Rng::seed_from_u64(5);
            let p = SkillProfile::at_skill(s, &mut a);
            assert!((p.misjudgement - n.misjudgement * (1.0 - s)).abs() < 1e-15);
            let mut b = ChaCha8Rng::seed_from_u64(5);
            let _ = SkillProfile::at_skill(1.0 - s, &mut b);
            assert_eq!(a, b, "same number of draws at any skill");
        }
        // A population's scale moves the misjudgement and nothing else.
        let (off, on) = (draw_profiles(40, 7, 0.0), draw_profiles(40, 7, 1.0));
        for (a, b) in off.iter().zip(&on) {
            assert_eq!(a.misjudgement, 0.0);
            assert_eq!(
                *a,
                SkillProfile {
                    misjudgement: 0.0,
                    ..b.clone()
                }
            );
        }
        assert!(on.iter().any(|p| p.misjudgement > 0.1));
        // Stored profiles from before the parameter read as 0.
        let mut old = serde_json::to_value(&e).expect("json");
        old.as_object_mut().expect("object").remove("misjudgement");
        let back: SkillProfile = serde_json::from_value(old).expect("reads");
        assert_eq!(back, e);
    }
}
