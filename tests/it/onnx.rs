//! ONNX Runtime is installed by `make` and loads by itself.

use ort::session::Session;
use ort::value::Tensor;

#[test]
fn ort_loads_the_installed_runtime_and_runs_a_tiny_graph() {
    let env =
        excaval::score::runtime::environment().expect("ONNX Runtime loads (run `make setup`)");
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_affine.onnx");
    let mut session = Session::builder(env)
        .and_then(|mut b| b.commit_from_file(path))
        .expect("model loads");
    assert_eq!(session.inputs()[0].name(), "x");
    assert_eq!(session.outputs()[0].name(), "y");
    let x = Tensor::from_array(([1usize, 3], vec![1.0f32, 2.0, 3.0].into_boxed_slice()))
        .expect("tensor");
    let out = session.run(ort::inputs!["x" => x]).expect("runs");
    let (shape, y) = out["y"].try_extract_tensor::<f32>().expect("f32 output");
    assert_eq!(shape.to_vec(), vec![1, 2]);
    // y = x·W + b with W = [[1,2],[3,4],[5,6]], b = [0.5, −0.5].
    assert_eq!(y, &[22.5, 27.5]);
}
