"""The pipeline on a tiny made-up dataset: features as the Rust side
computes them, the loss falls, the export round-trips through onnxruntime,
the manifest is complete, training is reproducible."""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import onnxruntime
import pytest

from excaval_pipeline import data
from excaval_pipeline.pipeline import run
from excaval_pipeline.settings import TrainSettings

Trained = tuple[str, str, dict[str, Any], TrainSettings]

COLUMNS = [
    data.SESSION_ID,
    data.TIME_STEP,
    data.SCORE,
    *data.DYNAMIC_FEATURES,
    *data.SAFETY_FEATURES,
    "Number of times user had to restart an arc",
    "Exercise Number of goals met",
    "Exercise Time",
    data.TRAINEE_ID,
]


def write_dataset(path: str, rng: np.random.Generator) -> None:
    """Six experts (low, steady engine load, no infractions) and four
    novices (high, jumpy load, infractions), 90 s at 2 Hz each."""
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(COLUMNS)
        for k in range(10):
            expert = k < 6
            level = 15.0 if expert else 50.0
            counters = np.zeros(5)
            for i in range(180):
                t = i * 0.5
                noise = rng.normal(0, 0.5 if expert else 6.0)
                power = level + noise + 3 * np.sin(t / 7)
                if not expert and i % 40 == 39:
                    counters[rng.integers(0, 5)] += 1
                delta = 0.0 if expert or i == 0 else -float(i % 40 == 39) * 10
                w.writerow([f"s{k}", t, delta, power, power * 1.8 + 2, power / 4, *counters, 0, i // 20, t, f"op{k}"])


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> Trained:
    d = tmp_path_factory.mktemp("tiny")
    csv_path = os.path.join(d, "tiny.csv")
    write_dataset(csv_path, np.random.default_rng(1))
    settings = TrainSettings(epochs=60, patience=60, train_experts=4)
    out = os.path.join(d, "models")
    manifest = run(csv_path, out, settings)
    return csv_path, out, manifest, settings


def test_resampling_holds_the_latest_sample_like_the_rust_side() -> None:
    times = np.array([0.0, 0.4, 1.0, 2.5])
    values = np.array([[1.0], [2.0], [3.0], [4.0]])
    out = data.resample(times, values, 1.0)
    assert out[:, 0].tolist() == [1.0, 3.0, 3.0]
    assert data.resample(times, values, 2.0)[:, 0].tolist() == [1.0, 2.0, 3.0, 3.0, 3.0, 4.0]


def test_windows_pad_with_the_first_sample_and_count_within_the_window() -> None:
    pts = np.arange(10, dtype=float).reshape(5, 2)
    w = data.window_at(pts, 1, 4)
    assert w[:, 0].tolist() == [0.0, 0.0, 0.0, 2.0]
    counters = np.array([[0.0], [1.0], [1.0], [3.0], [3.0]])
    assert data.safety_at(counters, 1, 2).tolist() == [1.0]
    assert data.safety_at(counters, 4, 2).tolist() == [2.0]


def test_the_loss_falls(trained: Trained) -> None:
    _, _, manifest, _ = trained
    for model in ("dynamics", "safety"):
        rec = manifest["training"][model]
        assert rec["best_epoch_train_loss"] < rec["first_train_loss"], (model, rec)


def test_the_export_round_trips_through_onnxruntime(trained: Trained) -> None:
    _, out, manifest, _ = trained
    assert manifest["training"]["onnx_vs_pytorch_max_abs"] < 1e-5
    with open(os.path.join(out, "golden.json")) as f:
        golden = json.load(f)
    for model, file, name in (
        ("dynamics", "dynamics_encoder.onnx", "window"),
        ("safety", "safety_encoder.onnx", "counts"),
    ):
        sess = onnxruntime.InferenceSession(os.path.join(out, file), providers=["CPUExecutionProvider"])
        assert [i.name for i in sess.get_inputs()] == [name]
        assert [o.name for o in sess.get_outputs()] == ["mu", "logvar"]
        mu, logvar = sess.run(None, {name: np.array(golden[model][name], dtype=np.float32)})
        assert np.abs(mu - np.array(golden[model]["mu"])).max() < 1e-5
        assert np.abs(logvar - np.array(golden[model]["logvar"])).max() < 1e-5


def test_the_manifest_is_complete(trained: Trained) -> None:
    _, out, manifest, _ = trained
    with open(os.path.join(out, "manifest.json")) as f:
        on_disk = json.load(f)
    assert on_disk == json.loads(json.dumps(manifest))
    for key in ("format", "sample_rate_hz", "window", "dynamics", "safety", "training", "versions", "validation"):
        assert key in on_disk, key
    d, s = on_disk["dynamics"], on_disk["safety"]
    assert d["features"] == data.DYNAMIC_FEATURES
    assert s["features"] == data.SAFETY_FEATURES
    assert len(d["min"]) == len(d["max"]) == len(d["expert_range"]) == 3
    for spec, k in ((d, d["latent"]), (s, s["latent"])):
        assert len(spec["expert"]["mean"]) == k
        cov = np.array(spec["expert"]["cov"])
        assert cov.shape == (k, k)
        assert np.all(np.linalg.eigvalsh(cov) > 0)
        assert spec["calibration"]["kl_zero"] > spec["calibration"]["kl_full"]
    assert on_disk["training"]["fingerprint"].startswith("sha256:")
    assert len(on_disk["training"]["train_operators"]) == 4
    for f in (d["encoder"], d["decoder"], s["encoder"]):
        assert os.path.isfile(os.path.join(out, f)), f
    v = on_disk["validation"]
    assert v["auroc"] >= 0.9, v  # the made-up novices are easy to tell apart


def test_training_is_reproducible(trained: Trained, tmp_path: Path) -> None:
    csv_path, out, manifest, settings = trained
    again = run(csv_path, str(tmp_path), settings)
    assert json.dumps(again) == json.dumps(manifest)
    for f in ("dynamics_encoder.onnx", "safety_encoder.onnx"):
        with open(os.path.join(out, f), "rb") as a, open(os.path.join(tmp_path, f), "rb") as b:
            assert a.read() == b.read(), f
