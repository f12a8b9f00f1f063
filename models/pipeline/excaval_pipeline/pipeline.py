"""The whole pipeline, job by job: data (read, split, resample, normalise),
train, calibrate (p_E, display calibration), select (the dynamics
candidates kept, on the tune split), evaluate (validation on
the test split), export (ONNX, golden vectors, manifest), and the
evaluation report."""

from __future__ import annotations

import dataclasses
import json
import logging
import os
from typing import Any

import torch

from .calibrate import calibrate
from .data import load
from .evaluate import evaluate, write_report
from .export import export
from .select import select
from .settings import TrainSettings
from .train import train

log = logging.getLogger("excaval_pipeline")

# PyTorch's intra-op threads while training. Its reductions split their work
# by thread count, so the count moves the trained weights' last bits (session
# 21, the default population on one host: 1 thread and 2 stop at the same
# epochs, test AUROC 0.978 and 0.980); pinned, the models do not depend on
# the host's core count. They still depend on its CPU (MKL's kernels): the
# committed models, retrained on another host, stop at the same epochs with
# AUROC 0.980 against 0.982 (models/README.md). Two: the 2-core machine's
# default, on which the committed models were trained.
TRAINING_THREADS = 2


def run(csv_path: str, out: str, settings: TrainSettings) -> dict[str, Any]:
    """Trains on ``csv_path`` and writes everything into ``out``; returns the
    manifest. Two runs with the same data and settings write the same
    bytes, on any number of cores (``TRAINING_THREADS``)."""
    torch.set_num_threads(TRAINING_THREADS)
    training = load(csv_path, settings)
    models = train(training, settings)
    calibration = calibrate(training, models, settings)
    models, calibration, candidates = select(training, models, calibration, settings)
    evaluation = evaluate(training, calibration, settings.seed)
    log.info("validation: %s", json.dumps(dataclasses.asdict(evaluation.validation)))
    os.makedirs(out, exist_ok=True)
    manifest = export(out, training, models, calibration, evaluation, settings, candidates)
    write_report(out, training, calibration, evaluation)
    return manifest
