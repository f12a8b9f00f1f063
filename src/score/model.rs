//! One ONNX model run with `ort`: loaded once, its input and output names
//! and shapes checked against what the manifest says, shared behind a
//! mutex (an `ort` session runs through `&mut`).

use std::path::Path;
use std::sync::Mutex;

use ort::session::Session;
use ort::value::{Tensor, TensorElementType, ValueType};

use super::ScoreError;

/// Expected shape of one input or output: `None` is the batch (dynamic)
/// dimension.
pub type Dims = Vec<Option<i64>>;

/// A loaded, checked model.
#[derive(Debug)]
pub struct OnnxModel {
    file: String,
    inputs: Vec<String>,
    outputs: Vec<String>,
    session: Mutex<Session>,
}

fn shape_text(d: &[i64]) -> String {
    let parts: Vec<String> = d
        .iter()
        .map(|v| {
            if *v < 0 {
                "batch".into()
            } else {
                v.to_string()
            }
        })
        .collect();
    format!("[{}]", parts.join(", "))
}

fn expected_text(d: &Dims) -> String {
    let parts: Vec<String> = d
        .iter()
        .map(|v| v.map_or("batch".into(), |n| n.to_string()))
        .collect();
    format!("[{}]", parts.join(", "))
}

impl OnnxModel {
    /// Load `path` and check it has exactly `inputs` and `outputs`
    /// (name and f32 shape each), in that order.
    pub fn load(
        path: &Path,
        inputs: &[(&str, Dims)],
        outputs: &[(&str, Dims)],
    ) -> Result<Self, ScoreError> {
        let file = path.display().to_string();
        let model_err = |why: String| ScoreError::Model {
            file: file.clone(),
            why,
        };
        if !path.is_file() {
            return Err(model_err("no such file".into()));
        }
        let env = crate::score::runtime::environment().map_err(|e| model_err(e.to_string()))?;
        let session = Session::builder(env)
            .and_then(|b| b.with_intra_threads(1).map_err(Into::into))
            .and_then(|mut b| b.commit_from_file(path))
            .map_err(|e| model_err(format!("ONNX Runtime cannot load it: {e}")))?;
        for (kind, expected, actual) in [
            ("input", inputs, session.inputs()),
            ("output", outputs, session.outputs()),
        ] {
            let names: Vec<&str> = actual.iter().map(|o| o.name()).collect();
            let want: Vec<&str> = expected.iter().map(|(n, _)| *n).collect();
            if names != want {
                return Err(model_err(format!(
                    "{kind}s are {names:?}, the manifest needs {want:?}"
                )));
            }
            for ((name, dims), outlet) in expected.iter().zip(actual) {
                let ValueType::Tensor { ty, shape, .. } = outlet.dtype() else {
                    return Err(model_err(format!("{kind} {name} is not a tensor")));
                };
                if *ty != TensorElementType::Float32 {
                    return Err(model_err(format!("{kind} {name} is {ty:?}, not f32")));
                }
                let fits = shape.len() == dims.len()
                    && shape
                        .iter()
                        .zip(dims)
                        .all(|(s, d)| d.is_none_or(|d| *s == d));
                if !fits {
                    return Err(model_err(format!(
                        "{kind} {name} has shape {}, the manifest needs {}",
                        shape_text(shape),
                        expected_text(dims)
                    )));
                }
            }
        }
        Ok(Self {
            file,
            inputs: inputs.iter().map(|(n, _)| n.to_string()).collect(),
            outputs: outputs.iter().map(|(n, _)| n.to_string()).collect(),
            session: Mutex::new(session),
        })
    }

    /// Run on `inputs` (row-major data and shape, in input order); the
    /// outputs' data in output order.
    pub fn run(&self, inputs: Vec<(Vec<f32>, Vec<usize>)>) -> Result<Vec<Vec<f32>>, ScoreError> {
        let run_err = |why: String| ScoreError::Run {
            file: self.file.clone(),
            why,
        };
        let mut feeds = Vec::with_capacity(inputs.len());
        for (name, (data, shape)) in self.inputs.iter().zip(inputs) {
            let t = Tensor::from_array((shape, data.into_boxed_slice()))
                .map_err(|e| run_err(e.to_string()))?;
            feeds.push((name.clone(), t));
        }
        let mut session = self
            .session
            .lock()
            .map_err(|_| run_err("a previous run panicked".into()))?;
        let out = session.run(feeds).map_err(|e| run_err(e.to_string()))?;
        self.outputs
            .iter()
            .map(|name| {
                let (_, data) = out[name.as_str()]
                    .try_extract_tensor::<f32>()
                    .map_err(|e| run_err(e.to_string()))?;
                Ok(data.to_vec())
            })
            .collect()
    }
}
