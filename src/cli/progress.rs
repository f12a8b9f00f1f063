//! Progress of long command-line jobs, drawn by indicatif on a terminal
//! (and hidden elsewhere: logs and CI get the job's own summary line).

use indicatif::{ProgressBar, ProgressStyle};

/// A bar labelled `label` for `total` items, on standard error.
pub fn bar(label: &str, total: usize) -> ProgressBar {
    let bar = ProgressBar::new(total as u64);
    let style = ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} {elapsed} (eta {eta})")
        .map(|s| s.progress_chars("#>."))
        .unwrap_or_else(|_| ProgressStyle::default_bar());
    bar.set_style(style);
    bar.set_message(label.to_string());
    bar
}
