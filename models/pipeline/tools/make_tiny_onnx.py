"""Write tests/data/tiny_affine.onnx: y = x @ W + b for a 1x3 input.

A hand-built graph so the Rust test can prove ONNX Runtime loads and runs
without PyTorch. Run: python models/pipeline/tools/make_tiny_onnx.py
"""
import onnx
from onnx import TensorProto, helper

W = [[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]]
B = [0.5, -0.5]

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
onnx.save(model, "tests/data/tiny_affine.onnx")
