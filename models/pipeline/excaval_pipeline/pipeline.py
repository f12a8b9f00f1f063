"""The whole pipeline, job by job: data (read, split, resample, normalise),
train, calibrate (p_E, display calibration), evaluate (validation on
the test split), export (ONNX, golden vectors, manifest), and the
evaluation report."""

from __future__ import annotations

import dataclasses
import json
import logging
import os
from typing import Any

from .calibrate import calibrate
from .data import load
from .evaluate import evaluate, write_report
from .export import export
from .settings import TrainSettings
from .train import train

log = logging.getLogger("excaval_pipeline")


def run(csv_path: str, out: str, settings: TrainSettings) -> dict[str, Any]:
    """Trains on ``csv_path`` and writes everything into ``out``; returns the
    manifest. Two runs with the same data and settings write the same
    bytes."""
    training = load(csv_path, settings)
    models = train(training, settings)
    calibration = calibrate(training, models, settings)
    evaluation = evaluate(training, calibration, settings.seed)
    log.info("validation: %s", json.dumps(dataclasses.asdict(evaluation.validation)))
    os.makedirs(out, exist_ok=True)
    manifest = export(out, training, models, calibration, evaluation, settings)
    write_report(out, training, calibration, evaluation)
    return manifest
