//! Where the tick driver's threads start: each tick thread at the tick
//! niceness and pinned to a CPU of its own, the builder at the I/O
//! niceness ([`super::priority`]). Nothing else in `live` spawns or pins.

use std::sync::{mpsc as std_mpsc, Arc};

use super::priority;
use super::worker::{self, Command};
use super::{builder, LiveConfig, LiveStats, NewSession};
use crate::storage::Writer;

/// Start tick thread `k`; returns its command queue. A thread that cannot
/// start is logged (its queue then refuses sessions, which the builder
/// ends as `interrupted`).
pub(crate) fn spawn_tick(
    k: usize,
    config: Arc<LiveConfig>,
    writer: Writer,
    stats: Arc<LiveStats>,
    builder: std_mpsc::Sender<NewSession>,
) -> std_mpsc::Sender<Command> {
    let (tx, rx) = std_mpsc::channel();
    let spawned = std::thread::Builder::new()
        .name(format!("excaval-tick-{k}"))
        .spawn(move || {
            if config.priorities.tick != 0 {
                priority::apply(config.priorities.tick, "tick worker");
            }
            if config.priorities.pin_ticks {
                pin(k, config.workers.max(1));
            }
            worker::run(&rx, &config, &writer, &stats, &builder)
        });
    if let Err(e) = spawned {
        tracing::error!(error = %e, "could not start a tick worker");
    }
    tx
}

/// Pin tick thread `k` of `threads` to a CPU of its own, if there are
/// enough; otherwise (or refused) it floats, with a warning.
fn pin(k: usize, threads: usize) {
    let allowed = priority::allowed_cpus();
    let Some(cpu) = priority::tick_cpu(k, threads, &allowed) else {
        tracing::warn!(
            threads,
            cpus = allowed.len(),
            "more tick threads than CPUs: not pinned"
        );
        return;
    };
    if let Err(e) = priority::pin_current_thread(cpu) {
        tracing::warn!(error = %e, "tick thread not pinned");
    }
}

/// Start the builder thread on `rx`, handing sessions to `workers`.
pub(crate) fn spawn_builder(
    rx: std_mpsc::Receiver<NewSession>,
    config: Arc<LiveConfig>,
    writer: Writer,
    workers: Arc<Vec<std_mpsc::Sender<Command>>>,
    stats: Arc<LiveStats>,
) {
    let spawned = std::thread::Builder::new()
        .name("excaval-builder".into())
        .spawn(move || {
            if config.priorities.io != 0 {
                priority::apply(config.priorities.io, "session builder");
            }
            builder::run(&rx, &config, &writer, &workers, &stats)
        });
    if let Err(e) = spawned {
        tracing::error!(error = %e, "could not start the session builder");
    }
}
