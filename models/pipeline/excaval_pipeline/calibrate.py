"""The calibrate job: the expert reference p_E from the train split's
expert posteriors, and the display calibration from the tune split's
per-step KLs to it (never from the test split, which only checks it)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from . import data
from .data import TrainingData
from .scoring import (
    DisplayCalibration,
    ExpertReference,
    Gaussian,
    StepKLs,
    display_calibration,
    expert_reference,
    step_kls,
)
from .settings import TrainSettings
from .train import TrainedModels

# The references a KL can be taken against (``TrainSettings.reference``).
REFERENCES = ("expert", "prior")


def standard(k: int) -> Gaussian:
    """The prior N(0, I) of a k-dimensional latent."""
    return Gaussian(np.zeros(k), np.eye(k))


@dataclass(frozen=True)
class Calibration:
    """The calibrate job's output."""

    reference: ExpertReference
    dynamic: DisplayCalibration
    safety: DisplayCalibration
    step_kls: dict[str, StepKLs]  # of every tune and test session, by session id


def calibrate(training: TrainingData, models: TrainedModels, settings: TrainSettings) -> Calibration:
    w = settings.window
    lo, hi = training.feature_min, training.feature_max
    xd = data.dynamic_windows(training.train_sessions, lo, hi, w)
    xs = data.safety_inputs(training.train_sessions, w, settings.safety_counts)
    with torch.no_grad():
        mu_d, lv_d = models.dynamics.encode(xd)
        mu_s, lv_s = models.safety.encode(xs)
    if settings.reference == "prior":
        reference = ExpertReference(dynamic=standard(mu_d.shape[1]), safety=standard(mu_s.shape[1]))
    elif settings.reference == "expert":
        reference = ExpertReference(
            dynamic=expert_reference(mu_d.double().numpy(), lv_d.double().numpy()),
            safety=expert_reference(mu_s.double().numpy(), lv_s.double().numpy()),
        )
    else:
        raise SystemExit(f"unknown reference {settings.reference!r}: one of {', '.join(REFERENCES)}")
    scored = [*training.tune_sessions, *training.test_sessions]
    kls = {
        s.id: step_kls(
            s, models.dynamics, models.safety, reference, lo, hi, w, settings.safety_counts, settings.dynamic_score
        )
        for s in scored
    }
    experts = [s for s in training.tune_sessions if s.expert]
    # Without tune novices (a population of experts only), the tune experts'
    # own worst steps set zero marks.
    novices = [s for s in training.tune_sessions if not s.expert] or experts
    dynamic = display_calibration(
        np.concatenate([kls[s.id].dynamic for s in experts]), np.concatenate([kls[s.id].dynamic for s in novices])
    )
    safety = display_calibration(
        np.concatenate([kls[s.id].safety for s in experts]), np.concatenate([kls[s.id].safety for s in novices])
    )
    return Calibration(reference, dynamic, safety, kls)
