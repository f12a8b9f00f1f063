//! Finding and loading ONNX Runtime (`ort` with `load-dynamic`).
//!
//! The library is looked up, in order: `ORT_DYLIB_PATH`; `.ort/lib/` beside
//! the executable or up to three folders above it (so `target/release/excaval`
//! finds the repository's `.ort/`); `.ort/lib/` in the current directory; the
//! `.ort/lib/` of the source tree the binary was built from. `make` installs it
//! there from the `onnxruntime` wheel on PyPI.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// File name of the shared library.
pub const LIBRARY: &str = "libonnxruntime.so";

/// Errors finding or loading ONNX Runtime.
#[derive(Debug, thiserror::Error)]
pub enum OnnxError {
    /// No library was found anywhere.
    #[error("ONNX Runtime not found (looked in: {}); run `make setup` or set ORT_DYLIB_PATH", .searched.join(", "))]
    NotFound {
        /// Paths tried.
        searched: Vec<String>,
    },
    /// The library exists but could not be loaded.
    #[error("loading ONNX Runtime from {path}: {message}")]
    Load {
        /// The library path.
        path: String,
        /// What went wrong.
        message: String,
    },
    /// ort reported an error.
    #[error("ONNX Runtime: {0}")]
    Ort(String),
}

fn candidates() -> Vec<PathBuf> {
    let mut out = Vec::new();
    if let Ok(p) = std::env::var("ORT_DYLIB_PATH") {
        out.push(PathBuf::from(p));
        return out;
    }
    let rel = Path::new(".ort").join("lib").join(LIBRARY);
    if let Ok(exe) = std::env::current_exe() {
        let mut dir = exe.parent().map(Path::to_path_buf);
        for _ in 0..4 {
            let Some(d) = dir else { break };
            out.push(d.join(&rel));
            dir = d.parent().map(Path::to_path_buf);
        }
    }
    out.push(rel.clone());
    out.push(Path::new(env!("CARGO_MANIFEST_DIR")).join(rel));
    out
}

/// The ONNX Runtime library this process would load.
pub fn locate_library() -> Result<PathBuf, OnnxError> {
    let c = candidates();
    c.iter()
        .find(|p| p.is_file())
        .cloned()
        .ok_or_else(|| OnnxError::NotFound {
            searched: c.iter().map(|p| p.display().to_string()).collect(),
        })
}

static ENV: OnceLock<Result<ort::environment::Environment, String>> = OnceLock::new();

/// The process-wide ONNX Runtime environment, loaded on first use.
pub fn environment() -> Result<&'static ort::environment::Environment, OnnxError> {
    let path = locate_library()?;
    let env = ENV.get_or_init(|| {
        ort::init_from(&path)
            .map_err(|e| format!("{}: {e}", path.display()))?
            .with_name("excaval")
            .build()
            .map_err(|e| format!("{}: {e}", path.display()))
    });
    env.as_ref().map_err(|m| OnnxError::Load {
        path: path.display().to_string(),
        message: m.clone(),
    })
}
