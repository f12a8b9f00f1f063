"""``tools/make_tiny_onnx.py`` still writes the committed Rust test graph."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

PIPELINE = Path(__file__).resolve().parents[1]
COMMITTED = PIPELINE.parents[1] / "tests" / "data" / "tiny_affine.onnx"


def test_the_tool_writes_the_committed_tiny_graph(tmp_path: Path) -> None:
    out = tmp_path / "tiny_affine.onnx"
    subprocess.run([sys.executable, str(PIPELINE / "tools" / "make_tiny_onnx.py"), str(out)], check=True)
    assert out.read_bytes() == COMMITTED.read_bytes()
