//! When each session of a tick thread steps: its own 60 Hz beat in one of
//! [`SLOTS`] phase slots, lateness counted against its deadline, and no
//! catch-up burst after a stall.
//!
//! Why phase slots: new sessions take the least-loaded slot, so a worker's
//! work is spread over the period instead of all falling due at once (4
//! and 16 slots measured worse than 8). Pure but for the caller's
//! `Instant`s, so every rule is tested without sleeping.

use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use super::{LiveConfig, LiveStats, LATENESS_BOUNDS_MS};

/// Phase slots per tick period.
pub(crate) const SLOTS: u32 = 8;

/// A stall longer than this many periods is not caught up: the session
/// resumes on the beat.
const CATCH_UP_PERIODS: u32 = 5;

/// Ticks started later than this after their deadline count as late, ms.
const LATE_MS: f64 = 5.0;

/// One session's place in the schedule.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Beat {
    /// Phase slot within the period.
    pub slot: u32,
    /// When the next step is due.
    pub deadline: Instant,
}

/// The beat of one tick thread: its period cut into phase slots.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Schedule {
    period: Duration,
    slot_len: Duration,
    epoch: Instant,
}

impl Schedule {
    /// A schedule of `period`, its slots counted from `epoch`.
    pub(crate) fn new(period: Duration, epoch: Instant) -> Self {
        Self {
            period,
            slot_len: period / SLOTS,
            epoch,
        }
    }

    /// The wall-clock period of one physics step under `config` (its `dt`
    /// over the speed-up, which is bounded to 0.01–100).
    pub(crate) fn period_of(config: &LiveConfig) -> Duration {
        Duration::from_secs_f64(config.sim.dt / config.speedup.clamp(0.01, 100.0))
    }

    /// The beat of a session joining `beats`: the least-loaded phase slot,
    /// from the period after `now` on.
    pub(crate) fn place<'a>(
        &self,
        beats: impl IntoIterator<Item = &'a Beat>,
        now: Instant,
    ) -> Beat {
        let mut load = [0u32; SLOTS as usize];
        for b in beats {
            load[b.slot as usize] += 1;
        }
        let slot = (0..SLOTS).min_by_key(|k| load[*k as usize]).unwrap_or(0);
        let periods = (now - self.epoch).as_nanos() / self.period.as_nanos().max(1) + 1;
        Beat {
            slot,
            deadline: self.epoch + self.period * periods as u32 + self.slot_len * slot,
        }
    }

    /// When to wake: the earliest deadline, or one slot after `now` at the
    /// latest (to look for new sessions).
    pub(crate) fn wake_at<'a>(
        &self,
        beats: impl IntoIterator<Item = &'a Beat>,
        now: Instant,
    ) -> Instant {
        let latest = now + self.slot_len;
        beats
            .into_iter()
            .map(|b| b.deadline)
            .min()
            .map_or(latest, |d| d.min(latest))
    }

    /// Whether the session of `beat` is due at `now`. When it is, its
    /// lateness is counted in `stats` and the beat moves to its next
    /// deadline; after a stall of more than [`CATCH_UP_PERIODS`] it resumes
    /// one period after `now` instead of bursting to catch up.
    pub(crate) fn take_due(&self, beat: &mut Beat, now: Instant, stats: &LiveStats) -> bool {
        if beat.deadline > now {
            return false;
        }
        record_lateness(stats, beat.deadline, now);
        beat.deadline += self.period;
        if beat.deadline + self.period * CATCH_UP_PERIODS < now {
            beat.deadline = now + self.period;
        }
        true
    }
}

/// Count one session tick started at `now` against its `deadline`.
fn record_lateness(stats: &LiveStats, deadline: Instant, now: Instant) {
    let late_ms = now.saturating_duration_since(deadline).as_secs_f64() * 1e3;
    let bucket = LATENESS_BOUNDS_MS
        .iter()
        .position(|b| late_ms < *b)
        .unwrap_or(LATENESS_BOUNDS_MS.len());
    stats.lateness_buckets[bucket].fetch_add(1, Ordering::Relaxed);
    stats.ticks.fetch_add(1, Ordering::Relaxed);
    if late_ms > LATE_MS {
        stats.late_ticks.fetch_add(1, Ordering::Relaxed);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PERIOD: Duration = Duration::from_millis(16);

    fn ms(n: u64) -> Duration {
        Duration::from_millis(n)
    }

    #[test]
    fn new_sessions_take_the_least_loaded_slot_from_the_next_period_on() {
        let epoch = Instant::now();
        let s = Schedule::new(PERIOD, epoch);
        let now = epoch + ms(40); // within the third period
        let mut beats: Vec<Beat> = Vec::new();
        for _ in 0..SLOTS + 2 {
            let b = s.place(&beats, now);
            beats.push(b);
        }
        let slots: Vec<u32> = beats.iter().map(|b| b.slot).collect();
        assert_eq!(
            &slots[..SLOTS as usize],
            &(0..SLOTS).collect::<Vec<_>>()[..]
        );
        assert_eq!(&slots[SLOTS as usize..], &[0, 1], "then round again");
        for b in &beats {
            assert_eq!(b.deadline, epoch + PERIOD * 3 + (PERIOD / SLOTS) * b.slot);
            assert!(b.deadline > now);
        }
    }

    #[test]
    fn a_thread_wakes_at_the_earliest_deadline_or_after_one_slot() {
        let epoch = Instant::now();
        let s = Schedule::new(PERIOD, epoch);
        assert_eq!(s.wake_at(&[], epoch), epoch + PERIOD / SLOTS);
        let soon = Beat {
            slot: 0,
            deadline: epoch + ms(1),
        };
        let later = Beat {
            slot: 1,
            deadline: epoch + ms(9),
        };
        assert_eq!(s.wake_at(&[later, soon], epoch), epoch + ms(1));
        assert_eq!(s.wake_at(&[later], epoch), epoch + PERIOD / SLOTS);
    }

    #[test]
    fn a_due_tick_keeps_its_beat_and_its_lateness_is_counted() {
        let epoch = Instant::now();
        let s = Schedule::new(PERIOD, epoch);
        let stats = LiveStats::default();
        let mut b = Beat {
            slot: 2,
            deadline: epoch + ms(10),
        };
        assert!(!s.take_due(&mut b, epoch + ms(9), &stats), "not yet");
        assert_eq!(stats.ticks.load(Ordering::Relaxed), 0);
        // 3 ms late: the next deadline is one period after the last, not
        // after now.
        assert!(s.take_due(&mut b, epoch + ms(13), &stats));
        assert_eq!(b.deadline, epoch + ms(10) + PERIOD);
        // 7 ms late: a late tick.
        assert!(s.take_due(&mut b, epoch + ms(33), &stats));
        assert_eq!(stats.ticks.load(Ordering::Relaxed), 2);
        assert_eq!(stats.late_ticks.load(Ordering::Relaxed), 1);
        let buckets: Vec<u64> = stats
            .lateness_buckets
            .iter()
            .map(|b| b.load(Ordering::Relaxed))
            .collect();
        assert_eq!(buckets, [0, 0, 1, 1, 0, 0], "< 5 ms and < 10 ms");
    }

    #[test]
    fn after_a_stall_a_session_resumes_on_the_beat_without_a_burst() {
        let epoch = Instant::now();
        let s = Schedule::new(PERIOD, epoch);
        let stats = LiveStats::default();
        let mut b = Beat {
            slot: 0,
            deadline: epoch,
        };
        let now = epoch + PERIOD * 20;
        assert!(s.take_due(&mut b, now, &stats));
        assert_eq!(b.deadline, now + PERIOD, "one period on, not 19 ticks owed");
        assert!(!s.take_due(&mut b, now, &stats));
        // A short delay (within the catch-up bound) is caught up.
        let mut b = Beat {
            slot: 0,
            deadline: epoch,
        };
        let now = epoch + PERIOD * 3;
        assert!(s.take_due(&mut b, now, &stats));
        assert_eq!(b.deadline, epoch + PERIOD);
        assert!(s.take_due(&mut b, now, &stats), "owed ticks come next");
    }
}
