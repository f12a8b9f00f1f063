"""The export job: what the Rust scorer loads — the ONNX models, the golden
vectors its parity test runs, the manifest — and the PyTorch weights for
the eager-mode benchmark."""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import platform
from collections.abc import Sequence
from typing import Any

import numpy as np
import onnx
import onnxruntime
import torch
from torch import nn

from . import data
from .calibrate import Calibration
from .data import TrainingData
from .evaluate import Evaluation
from .nets import DynamicsDecoder, Encoder
from .scoring import CALIBRATION_MEANING, display, posterior_kl, step_kls
from .select import Candidate
from .settings import TrainSettings
from .train import TrainedModels

log = logging.getLogger("excaval_pipeline")

DYNAMICS_ENCODER = "dynamics_encoder.onnx"
DYNAMICS_DECODER = "dynamics_decoder.onnx"
SAFETY_ENCODER = "safety_encoder.onnx"
# Format 2: the manifest has a dynamics ensemble (``dynamics.ensemble``);
# a single model is written as format 1, which builds before the ensemble
# read as well.
MANIFEST_FORMAT = 1
ENSEMBLE_FORMAT = 2


def member_encoder(k: int) -> str:
    """The ONNX file of the dynamics ensemble's member k ≥ 1 (member 0's is
    ``DYNAMICS_ENCODER``)."""
    return f"dynamics_encoder_{k}.onnx"


def export_onnx(
    model: nn.Module,
    args: tuple[torch.Tensor, ...],
    names_in: list[str],
    names_out: list[str],
    dynamic: dict[str, dict[int, str]],
    path: str,
) -> None:
    torch.onnx.export(
        model,
        args,
        path,
        input_names=names_in,
        output_names=names_out,
        dynamic_axes=dynamic,
        opset_version=17,
        dynamo=False,
    )
    onnx.checker.check_model(onnx.load(path))


def ort_outputs(path: str, feeds: dict[str, torch.Tensor]) -> list[np.ndarray[Any, Any]]:
    sess = onnxruntime.InferenceSession(path, providers=["CPUExecutionProvider"])
    outputs: list[np.ndarray[Any, Any]] = sess.run(None, {k: v.numpy() for k, v in feeds.items()})
    return outputs


def as_list(t: torch.Tensor) -> Any:
    """A tensor as nested lists of Python floats (float32 values widened to
    float64, so JSON holds them exactly)."""
    return t.numpy().astype(float).tolist()


# Points of the golden stream: past the first window, so the prediction
# error's every case (t = 0, partial and full overlap) is in it.
GOLDEN_STREAM_POINTS = 48


def golden_stream(
    training: TrainingData, models: TrainedModels, calibration: Calibration, settings: TrainSettings
) -> dict[str, Any]:
    """One test session's first points as the Rust scorer reads them (the
    metrics at the model rate, time k / rate) and the per-point measures
    and display scores the pipeline gives them: the end-to-end parity case
    (features, derived kinds, the dynamic measure, the safety KL)."""
    s = max(training.test_sessions, key=lambda x: (float(x.safety[-1].sum()), x.id))
    n = min(GOLDEN_STREAM_POINTS, len(s.dynamic))
    head = dataclasses.replace(s, dynamic=s.dynamic[:n], safety=s.safety[:n], metrics=s.metrics[:n])
    lo, hi = training.feature_min, training.feature_max
    m = step_kls(
        head,
        models.dynamics,
        models.safety,
        calibration.reference,
        lo,
        hi,
        settings.window,
        settings.safety_counts,
        settings.dynamic_score,
        [(e.model, e.reference) for e in calibration.ensemble],
    )
    return {
        "session": s.id,
        "time": (np.arange(n) / settings.sample_rate_hz).tolist(),
        "metrics": {
            **{f: head.metrics[:, j].tolist() for j, f in enumerate(training.dynamic_features)},
            **{f: head.safety[:, j].tolist() for j, f in enumerate(data.SAFETY_FEATURES)},
        },
        # The ensemble's: its members' mean measure and display score.
        "dynamic_measure": m.dynamic_measure().tolist(),
        "kl_safety": m.safety.tolist(),
        "dynamic": calibration.dynamic_display(m).tolist(),
        "safety": display(m.safety, calibration.safety).tolist(),
    }


def export(
    out: str,
    training: TrainingData,
    models: TrainedModels,
    calibration: Calibration,
    evaluation: Evaluation,
    settings: TrainSettings,
    candidates: Sequence[Candidate] = (),
) -> dict[str, Any]:
    """Writes the models, ``golden.json`` and ``manifest.json`` into ``out``
    (which must exist); returns the manifest. ``candidates``: every dynamics
    candidate `select` chose from, recorded in ``training``."""
    w = settings.window
    lo, hi = training.feature_min, training.feature_max
    dyn, safe = models.dynamics, models.safety
    ref = calibration.reference

    # The PyTorch weights too, for the eager-mode comparison benchmark.
    torch.save(dyn.state_dict(), os.path.join(out, "dynamics_vae.pt"))
    torch.save(safe.state_dict(), os.path.join(out, "safety_vae.pt"))

    # Example inputs to trace the models with (the graphs do not depend on
    # their values; these are the training experts' first windows).
    xd = data.dynamic_windows(training.train_sessions, lo, hi, w)
    xs = data.safety_inputs(training.train_sessions, w, settings.safety_counts)
    with torch.no_grad():
        mu_d, _ = dyn.encode(xd)
    batch = {0: "batch"}
    export_onnx(
        Encoder(dyn),
        (xd[:2],),
        ["window"],
        ["mu", "logvar"],
        {"window": batch, "mu": batch, "logvar": batch},
        os.path.join(out, DYNAMICS_ENCODER),
    )
    export_onnx(
        Encoder(safe),
        (xs[:2],),
        ["counts"],
        ["mu", "logvar"],
        {"counts": batch, "mu": batch, "logvar": batch},
        os.path.join(out, SAFETY_ENCODER),
    )
    export_onnx(
        DynamicsDecoder(dyn, w),
        (mu_d[:2], xd[:2, -1]),
        ["z", "first"],
        ["prediction"],
        {"z": batch, "first": batch, "prediction": batch},
        os.path.join(out, DYNAMICS_DECODER),
    )

    # Golden vectors: test inputs and the PyTorch outputs. A generator
    # of their own, so that choosing them draws nothing from training's.
    g = torch.Generator().manual_seed(settings.seed + 1)
    vd = data.dynamic_windows(training.test_sessions, lo, hi, w)
    vs = data.safety_inputs(training.test_sessions, w, settings.safety_counts)
    pick_d = vd[torch.randperm(len(vd), generator=g)[:8]]
    nonzero = vs[vs.sum(1) > 0][:4]
    pick_s = torch.cat([vs[:2], nonzero, torch.tensor([[1.0, 0, 0, 0, 0], [4.0, 2, 3, 1, 2]])])
    with torch.no_grad():
        gd_mu, gd_lv = dyn.encode(pick_d)
        gs_mu, gs_lv = safe.encode(pick_s)
        gpred = dyn.decode(gd_mu, pick_d[:, -1], w)
    worst = 0.0
    for file, feeds, outs in [
        (DYNAMICS_ENCODER, {"window": pick_d}, [gd_mu, gd_lv]),
        (SAFETY_ENCODER, {"counts": pick_s}, [gs_mu, gs_lv]),
        (DYNAMICS_DECODER, {"z": gd_mu, "first": pick_d[:, -1]}, [gpred]),
    ]:
        for a, b in zip(ort_outputs(os.path.join(out, file), feeds), outs, strict=True):
            worst = max(worst, float(np.abs(a - b.numpy()).max()))
    # The further members of the dynamics ensemble: an encoder each, checked
    # on the same windows.
    members = []
    for k, member in enumerate(calibration.ensemble, start=1):
        file = member_encoder(k)
        export_onnx(
            Encoder(member.model),
            (xd[:2],),
            ["window"],
            ["mu", "logvar"],
            {"window": batch, "mu": batch, "logvar": batch},
            os.path.join(out, file),
        )
        with torch.no_grad():
            m_mu, m_lv = member.model.encode(pick_d)
        for a, b in zip(ort_outputs(os.path.join(out, file), {"window": pick_d}), [m_mu, m_lv], strict=True):
            worst = max(worst, float(np.abs(a - b.numpy()).max()))
        members.append(
            {
                "encoder": file,
                "mu": as_list(m_mu),
                "logvar": as_list(m_lv),
                "kl": posterior_kl(m_mu, m_lv, member.reference).tolist(),
            }
        )
    log.info("ONNX Runtime vs PyTorch on the golden vectors: max |diff| %.2e", worst)
    golden: dict[str, Any] = {
        "dynamics": {
            "window": as_list(pick_d),
            "mu": as_list(gd_mu),
            "logvar": as_list(gd_lv),
            "kl": posterior_kl(gd_mu, gd_lv, ref.dynamic).tolist(),
        },
        "safety": {
            "counts": as_list(pick_s),
            "mu": as_list(gs_mu),
            "logvar": as_list(gs_lv),
            "kl": posterior_kl(gs_mu, gs_lv, ref.safety).tolist(),
        },
        "decoder": {"z": as_list(gd_mu), "first": as_list(pick_d[:, -1]), "prediction": as_list(gpred)},
        "stream": golden_stream(training, models, calibration, settings),
    }
    if members:
        # Each further member's outputs on ``dynamics.window``.
        golden["ensemble"] = members
    with open(os.path.join(out, "golden.json"), "w") as f:
        json.dump(golden, f)

    ensemble = [
        {
            "seed": trained.seed,
            "encoder": member_encoder(k),
            "expert": {"mean": member.reference.mean.tolist(), "cov": member.reference.cov.tolist()},
            "calibration": {**dataclasses.asdict(member.calibration), "meaning": CALIBRATION_MEANING},
            "training": dataclasses.asdict(trained.record),
        }
        for k, (member, trained) in enumerate(zip(calibration.ensemble, models.ensemble, strict=True), start=1)
    ]
    manifest = {
        "format": ENSEMBLE_FORMAT if ensemble else MANIFEST_FORMAT,
        "sample_rate_hz": settings.sample_rate_hz,
        "window": w,
        "expert_rule": data.EXPERT_RULE,
        # What the KLs are taken against: the `expert` fields below are p_E,
        # or N(0, I) for "prior".
        "reference": settings.reference,
        "dynamics": {
            "features": training.dynamic_features,
            "kinds": training.kinds,
            # The goals of a completed course, from which a held rate holds
            # (absent without one).
            **({"course_goals": training.course_goals} if training.course_goals is not None else {}),
            # The pace's cap per % of the dial (absent without one).
            **({"pace_cap": training.pace_cap} if training.pace_cap is not None else {}),
            "score": settings.dynamic_score,
            "min": lo.tolist(),
            "max": hi.tolist(),
            "latent": settings.dyn_latent,
            "hidden": settings.hidden,
            "encoder": DYNAMICS_ENCODER,
            "decoder": DYNAMICS_DECODER,
            "expert": {"mean": ref.dynamic.mean.tolist(), "cov": ref.dynamic.cov.tolist()},
            "calibration": {**dataclasses.asdict(calibration.dynamic), "meaning": CALIBRATION_MEANING},
            "expert_range": training.expert_range,
            # The further members of the dynamics ensemble (none for a single
            # model): the fields above are its first member's.
            **({"ensemble": ensemble} if ensemble else {}),
        },
        "safety": {
            "features": data.SAFETY_FEATURES,
            "counts": settings.safety_counts,
            "latent": settings.safe_latent,
            "encoder": SAFETY_ENCODER,
            "expert": {"mean": ref.safety.mean.tolist(), "cov": ref.safety.cov.tolist()},
            "calibration": {**dataclasses.asdict(calibration.safety), "meaning": CALIBRATION_MEANING},
        },
        "training": {
            "data": training.source,
            "fingerprint": "sha256:" + training.fingerprint,
            "sessions": len(training.sessions),
            "splits": {
                **dataclasses.asdict(training.splits),
                "expert_shares": list(data.EXPERT_SHARES),
                "other_shares": list(data.OTHER_SHARES),
            },
            "settings": dataclasses.asdict(settings),
            "dynamics": dataclasses.asdict(models.dynamics_record),
            "safety": dataclasses.asdict(models.safety_record),
            # The dynamics candidates and which were kept (with more than one).
            **({"dynamics_candidates": [dataclasses.asdict(c) for c in candidates]} if candidates else {}),
            "onnx_vs_pytorch_max_abs": worst,
        },
        "versions": {
            "python": platform.python_version(),
            "torch": torch.__version__,
            "torch_threads": torch.get_num_threads(),
            "onnx": onnx.__version__,
            "onnxruntime": onnxruntime.__version__,
            "numpy": np.__version__,
        },
        "validation": dataclasses.asdict(evaluation.validation),
    }
    with open(os.path.join(out, "manifest.json"), "w") as f:
        json.dump(manifest, f, indent=1)
    return manifest
