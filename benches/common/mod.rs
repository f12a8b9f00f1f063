//! What the benchmarks that compare against PyTorch share: the median of
//! their rounds and the run of the pipeline's PyTorch side.

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Median of a round's figures (the upper one of an even count).
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The models venv's Python (`make models` installs it), where it would be.
pub fn venv_python(models: &Path) -> PathBuf {
    models.join(".venv").join("bin").join("python")
}

/// Run `python -m <module> <args…>` from `models/pipeline` and read the one
/// JSON object it prints; `None` when it did not run or printed something
/// else (the bench says so and goes on without the PyTorch figure).
pub fn run_pytorch<I, S>(
    python: &Path,
    models: &Path,
    module: &str,
    args: I,
) -> Option<serde_json::Value>
where
    I: IntoIterator<Item = S>,
    S: AsRef<OsStr>,
{
    Command::new(python)
        .arg("-m")
        .arg(module)
        .args(args)
        .current_dir(models.join("pipeline"))
        .output()
        .ok()
        .and_then(|o| serde_json::from_slice::<serde_json::Value>(&o.stdout).ok())
}

/// The line a round prints when the PyTorch side cannot run.
pub const PYTORCH_SKIPPED: &str =
    "; PyTorch side skipped (needs `make models`'s venv and `cargo bench`)";
