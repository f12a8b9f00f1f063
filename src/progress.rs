//! A progress bar on standard error for long command-line jobs: redrawn in
//! place on a terminal, a line every tenth of the way otherwise (logs, CI).

use std::io::{IsTerminal, Write};
use std::sync::Mutex;
use std::time::Instant;

/// A progress bar for `total` items.
#[derive(Debug)]
pub struct Bar {
    label: String,
    total: usize,
    tty: bool,
    started: Instant,
    /// Last tenth reported (non-terminal output).
    last_tenth: Mutex<usize>,
}

impl Bar {
    /// A bar labelled `label` for `total` items.
    pub fn new(label: &str, total: usize) -> Self {
        Self {
            label: label.to_string(),
            total: total.max(1),
            tty: std::io::stderr().is_terminal(),
            started: Instant::now(),
            last_tenth: Mutex::new(0),
        }
    }

    /// `done` items are finished.
    pub fn set(&self, done: usize) {
        let secs = self.started.elapsed().as_secs_f64();
        let mut err = std::io::stderr().lock();
        if self.tty {
            let width = 30;
            let filled = done.min(self.total) * width / self.total;
            let _ = write!(
                err,
                "\r{} [{}{}] {done}/{} {secs:.0} s",
                self.label,
                "#".repeat(filled),
                ".".repeat(width - filled),
                self.total
            );
            let _ = err.flush();
        } else if let Ok(mut last) = self.last_tenth.lock() {
            let tenth = done * 10 / self.total;
            if tenth > *last {
                *last = tenth;
                let _ = writeln!(err, "{} {done}/{} ({secs:.0} s)", self.label, self.total);
            }
        }
    }

    /// End the bar's line.
    pub fn finish(&self) {
        if self.tty {
            let _ = writeln!(std::io::stderr());
        }
    }
}
