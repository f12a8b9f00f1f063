//! Infraction bookkeeping: contact episodes, not contact frames.
//!
//! Definitions (the rubric counts these):
//! - **pole touched**: any machine part is in contact with a pole. One
//!   episode lasts until the contact has been absent for
//!   [`Episode::RELEASE`] (0.3 s), so one touch held for two seconds, or a
//!   bucket chattering against a pole, is one touch; touching again later is
//!   another;
//! - **pole fell**: a pole's axis tilts more than [`POLE_FALL_TILT`] (30°)
//!   from vertical; counted once per pole;
//! - **ball knocked**: a ball's centre leaves its pole top by more than
//!   [`BALL_KNOCK_DISTANCE`] (0.1 m); counted once per ball;
//! - **equipment collision**: the bucket or the stick touches the machine's
//!   own undercarriage, house, cab or counterweight (episodes as above);
//! - **environment collision**: a machine part other than the tracks
//!   touches the ground and, within that contact episode, one physics step
//!   carries a contact impulse above [`ENV_IMPULSE_THRESHOLD`] (300 N·s,
//!   about twice the bucket's weight over one 1/60 s step): resting the
//!   bucket gently on the ground is not a collision, striking it is.

use serde::{Deserialize, Serialize};

/// Tilt beyond which a pole has fallen, rad (30°).
pub const POLE_FALL_TILT: f64 = std::f64::consts::PI / 6.0;
/// Distance a ball's centre may move from its resting point before it counts
/// as knocked off, m.
pub const BALL_KNOCK_DISTANCE: f64 = 0.10;
/// Contact impulse over one step that makes a ground contact a collision, N·s.
pub const ENV_IMPULSE_THRESHOLD: f64 = 300.0;

/// A debounced contact episode.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Episode {
    active: bool,
    quiet: f64,
    /// Set once per episode by callers that count only qualifying episodes.
    pub counted: bool,
}

impl Episode {
    /// Time without contact that ends an episode, s.
    pub const RELEASE: f64 = 0.3;

    /// Advance by `dt`; returns true when a new episode starts.
    pub fn update(&mut self, contact: bool, dt: f64) -> bool {
        if contact {
            self.quiet = 0.0;
            if !self.active {
                self.active = true;
                self.counted = false;
                return true;
            }
        } else if self.active {
            self.quiet += dt;
            if self.quiet >= Self::RELEASE {
                self.active = false;
            }
        }
        false
    }

    /// Whether an episode is running.
    pub fn active(&self) -> bool {
        self.active
    }
}

/// The kinds of infraction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Infraction {
    /// A machine part touched a pole.
    PoleTouched,
    /// A pole fell over.
    PoleFell,
    /// A ball left its pole top.
    BallKnocked,
    /// Bucket or stick hit the machine's own body.
    EquipmentCollision,
    /// A machine part struck the ground.
    EnvironmentCollision,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_long_touch_is_one_episode() {
        let mut e = Episode::default();
        let mut starts = 0;
        for _ in 0..120 {
            starts += usize::from(e.update(true, 1.0 / 60.0));
        }
        assert_eq!(starts, 1);
    }

    #[test]
    fn chatter_is_one_episode_and_a_later_touch_is_another() {
        let mut e = Episode::default();
        let mut starts = 0;
        for k in 0..60 {
            starts += usize::from(e.update(k % 3 == 0, 1.0 / 60.0));
        }
        assert_eq!(starts, 1);
        for _ in 0..60 {
            starts += usize::from(e.update(false, 1.0 / 60.0));
        }
        starts += usize::from(e.update(true, 1.0 / 60.0));
        assert_eq!(starts, 2);
    }
}
