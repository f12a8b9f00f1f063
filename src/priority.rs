//! Thread priorities (Unix niceness) for the live server.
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

/// Niceness of the server's threads (−20 highest … 19 lowest, 0 the default).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Priorities {
    /// The tick threads (simulation). Below 0 needs `CAP_SYS_NICE`; without
    /// it they stay at 0.
    pub tick: i32,
    /// The I/O threads: WebSocket and REST (the async runtime's workers and
    /// blocking pool) and the database writer.
    pub io: i32,
}

impl Default for Priorities {
    fn default() -> Self {
        Self { tick: -10, io: 10 }
    }
}

impl Priorities {
    /// Every thread at niceness 0 (tests and tools that do not serve).
    pub const NORMAL: Self = Self { tick: 0, io: 0 };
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
    /// Not available on this platform.
    #[error("thread niceness is not supported on this platform")]
    Unsupported,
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
