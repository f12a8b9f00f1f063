"""Write tests/data/tiny_affine.onnx: y = x @ W + b for a 1x3 input.

A hand-built graph so the Rust test (``tests/it/onnx.rs``) can prove ONNX
Runtime loads and runs without PyTorch. Run with the pipeline's venv:
``models/.venv/bin/python models/pipeline/tools/make_tiny_onnx.py [OUT]``
(OUT defaults to the repository's ``tests/data/tiny_affine.onnx``; the
pipeline's tests check that the committed file is what this writes).
"""

from __future__ import annotations

import sys
from pathlib import Path

import onnx
from onnx import TensorProto, helper

W = [[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]]
B = [0.5, -0.5]
# models/pipeline/tools/ → the repository root.
DEFAULT_OUT = Path(__file__).resolve().parents[3] / "tests" / "data" / "tiny_affine.onnx"


def tiny_affine() -> onnx.ModelProto:
    x = helper.make_tensor_value_info("x", TensorProto.FLOAT, [1, 3])
    y = helper.make_tensor_value_info("y", TensorProto.FLOAT, [1, 2])
    w = helper.make_tensor("W", TensorProto.FLOAT, [3, 2], [v for row in W for v in row])
    b = helper.make_tensor("b", TensorProto.FLOAT, [2], B)
    graph = helper.make_graph(
        [helper.make_node("MatMul", ["x", "W"], ["xw"]), helper.make_node("Add", ["xw", "b"], ["y"])],
        "tiny_affine",
        [x],
        [y],
        initializer=[w, b],
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)], producer_name="excaval")
    model.ir_version = 8
    onnx.checker.check_model(model)
    return model


def main(argv: list[str]) -> None:
    out = Path(argv[0]) if argv else DEFAULT_OUT
    onnx.save(tiny_affine(), str(out))


if __name__ == "__main__":
    main(sys.argv[1:])
