//! Thread priorities (Unix niceness) and tick-thread CPU pinning for the
//! live server.
//!
//! Why: a session tick is late when its worker thread wakes at the deadline
//! and finds both cores busy with socket I/O, database writes or another
//! process. The scheduler gives a thread CPU in proportion to its weight, and
//! a waking thread of higher weight preempts at once, so the tick threads run
//! at a lower niceness than the I/O threads. Measured on the 2-core machine
//! with 300 sessions (README, "Load"): 6.3 % of ticks late by more than 5 ms
//! with every thread at niceness 0, about 1 % with the tick threads at −10 or
//! the I/O threads at +10.
//!
//! Raising a thread's priority (a niceness below 0) needs `CAP_SYS_NICE`;
//! lowering one never does, which is why the I/O threads are niced too: an
//! unprivileged server still puts its tick threads first.
//!
//! Each tick thread is also pinned to a CPU of its own (when there are no
//! more tick threads than CPUs): left to migrate, two tick threads now and
//! then share a core while the other runs I/O, and both fall behind.
//! Measured, 300 sessions: 0.30 and 0.44 % late ticks pinned, 0.55 and
//! 0.81 % not (runs interleaved).

/// Niceness of the server's threads (−20 highest … 19 lowest, 0 the default).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Priorities {
    /// The tick threads (simulation). Below 0 needs `CAP_SYS_NICE`; without
    /// it they stay at 0.
    pub tick: i32,
    /// The I/O threads: WebSocket and REST (the async runtime's workers and
    /// blocking pool) and the database writer.
    pub io: i32,
    /// Pin tick thread `k` to the `k`-th CPU the process may use (only when
    /// there are no more tick threads than such CPUs).
    pub pin_ticks: bool,
}

impl Default for Priorities {
    fn default() -> Self {
        Self {
            tick: -10,
            io: 10,
            pin_ticks: true,
        }
    }
}

impl Priorities {
    /// Every thread at niceness 0, none pinned (tests and tools that do not
    /// serve).
    pub const NORMAL: Self = Self {
        tick: 0,
        io: 0,
        pin_ticks: false,
    };
}

/// Errors setting a niceness.
#[derive(Debug, thiserror::Error)]
pub enum PriorityError {
    /// The system refused (EPERM/EACCES: raising a priority needs
    /// `CAP_SYS_NICE`).
    #[error("setting this thread's niceness to {nice}: {source}")]
    Refused {
        /// The niceness asked for.
        nice: i32,
        /// What the system said.
        source: std::io::Error,
    },
    /// The system refused to pin the thread.
    #[error("pinning this thread to CPU {cpu}: {source}")]
    Pin {
        /// The CPU asked for.
        cpu: usize,
        /// What the system said.
        source: std::io::Error,
    },
    /// Not available on this platform.
    #[error("thread niceness and pinning are not supported on this platform")]
    Unsupported,
}

/// The CPUs the calling thread may run on, in order.
#[cfg(target_os = "linux")]
pub fn allowed_cpus() -> Vec<usize> {
    match rustix::thread::sched_getaffinity(None) {
        Ok(set) => (0..rustix::thread::CpuSet::MAX_CPU)
            .filter(|c| set.is_set(*c))
            .collect(),
        Err(_) => Vec::new(),
    }
}

/// The CPUs the calling thread may run on (unknown off Linux).
#[cfg(not(target_os = "linux"))]
pub fn allowed_cpus() -> Vec<usize> {
    Vec::new()
}

/// Pin the calling thread to `cpu`.
#[cfg(target_os = "linux")]
pub fn pin_current_thread(cpu: usize) -> Result<(), PriorityError> {
    let mut set = rustix::thread::CpuSet::new();
    set.set(cpu);
    rustix::thread::sched_setaffinity(None, &set).map_err(|e| PriorityError::Pin {
        cpu,
        source: e.into(),
    })
}

/// Pin the calling thread to `cpu` (unsupported off Linux).
#[cfg(not(target_os = "linux"))]
pub fn pin_current_thread(_cpu: usize) -> Result<(), PriorityError> {
    Err(PriorityError::Unsupported)
}

/// The CPU tick thread `k` of `threads` is pinned to: the `k`-th allowed
/// one, or `None` when there are more tick threads than allowed CPUs (two
/// pinned to one CPU could never spread out).
pub fn tick_cpu(k: usize, threads: usize, allowed: &[usize]) -> Option<usize> {
    (threads <= allowed.len())
        .then(|| allowed.get(k).copied())
        .flatten()
}

/// Set the calling thread's niceness (not the process's: on Linux each
/// thread has its own, and threads it spawns later inherit it).
#[cfg(target_os = "linux")]
pub fn set_current_thread_nice(nice: i32) -> Result<(), PriorityError> {
    let tid = rustix::thread::gettid();
    rustix::process::setpriority_process(Some(tid), nice).map_err(|e| PriorityError::Refused {
        nice,
        source: e.into(),
    })
}

/// Set the calling thread's niceness (unsupported off Linux).
#[cfg(not(target_os = "linux"))]
pub fn set_current_thread_nice(_nice: i32) -> Result<(), PriorityError> {
    Err(PriorityError::Unsupported)
}

/// The calling thread's niceness.
#[cfg(target_os = "linux")]
pub fn current_thread_nice() -> Result<i32, PriorityError> {
    let tid = rustix::thread::gettid();
    rustix::process::getpriority_process(Some(tid)).map_err(|e| PriorityError::Refused {
        nice: 0,
        source: e.into(),
    })
}

/// The calling thread's niceness (unsupported off Linux).
#[cfg(not(target_os = "linux"))]
pub fn current_thread_nice() -> Result<i32, PriorityError> {
    Err(PriorityError::Unsupported)
}

/// Set the calling thread's niceness to `nice` unless it already is; a
/// refusal is logged (once per `role`'s thread) and the thread goes on at
/// its current niceness. Returns the niceness in force.
pub fn apply(nice: i32, role: &str) -> i32 {
    let current = current_thread_nice().unwrap_or(0);
    if current == nice {
        return current;
    }
    match set_current_thread_nice(nice) {
        Ok(()) => nice,
        Err(e) => {
            tracing::warn!(error = %e, role, nice, current, "thread priority unchanged");
            current
        }
    }
}

#[cfg(all(test, target_os = "linux"))]
mod tests {
    use super::*;

    #[test]
    fn tick_threads_get_distinct_allowed_cpus_or_none_when_outnumbering_them() {
        assert_eq!(tick_cpu(0, 2, &[3, 5]), Some(3));
        assert_eq!(tick_cpu(1, 2, &[3, 5]), Some(5));
        assert_eq!(tick_cpu(1, 3, &[3, 5]), None);
        assert_eq!(tick_cpu(0, 1, &[]), None);
    }

    #[test]
    fn a_pinned_thread_runs_only_on_its_cpu() {
        let allowed = allowed_cpus();
        assert!(!allowed.is_empty(), "this thread may run somewhere");
        let last = *allowed.last().expect("a cpu");
        let seen = std::thread::spawn(move || {
            pin_current_thread(last).expect("pinning to an allowed CPU");
            (allowed_cpus(), rustix::thread::sched_getcpu())
        })
        .join()
        .expect("thread");
        assert_eq!(seen, (vec![last], last));
    }

    #[test]
    fn lowering_a_threads_priority_needs_no_privilege_and_stays_on_that_thread() {
        let before = current_thread_nice().expect("niceness");
        let inside = std::thread::spawn(move || {
            let target = (before + 3).min(19);
            let applied = apply(target, "test");
            (applied, current_thread_nice().expect("niceness"))
        })
        .join()
        .expect("thread");
        assert_eq!(inside.0, inside.1);
        assert_eq!(inside.1, (before + 3).min(19));
        assert_eq!(current_thread_nice().expect("niceness"), before);
    }

    #[test]
    fn an_impossible_niceness_is_an_error_not_a_panic() {
        // Niceness is clamped by the kernel to −20 … 19; a refusal (no
        // CAP_SYS_NICE) must surface as an error and leave the thread as is.
        std::thread::spawn(|| {
            let before = current_thread_nice().expect("niceness");
            match set_current_thread_nice(-20) {
                Ok(()) => assert_eq!(current_thread_nice().expect("niceness"), -20),
                Err(PriorityError::Refused { nice, .. }) => {
                    assert_eq!(nice, -20);
                    assert_eq!(current_thread_nice().expect("niceness"), before);
                }
                Err(e) => panic!("unexpected error {e}"),
            }
        })
        .join()
        .expect("thread");
    }
}
