"""The calibrate job: the expert reference p_E from the training experts'
posteriors, and the display calibration from the held-out operators'
per-step KLs to it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from . import data
from .data import TrainingData
from .scoring import DisplayCalibration, ExpertReference, StepKLs, display_calibration, expert_reference, step_kls
from .settings import TrainSettings
from .train import TrainedModels


@dataclass(frozen=True)
class Calibration:
    """The calibrate job's output."""

    reference: ExpertReference
    dynamic: DisplayCalibration
    safety: DisplayCalibration
    step_kls: dict[str, StepKLs]  # of every held-out session, by session id


def calibrate(training: TrainingData, models: TrainedModels, settings: TrainSettings) -> Calibration:
    w = settings.window
    lo, hi = training.feature_min, training.feature_max
    xd = data.dynamic_windows(training.train_sessions, lo, hi, w)
    xs = data.safety_inputs(training.train_sessions, w)
    with torch.no_grad():
        mu_d, lv_d = models.dynamics.encode(xd)
        mu_s, lv_s = models.safety.encode(xs)
    reference = ExpertReference(
        dynamic=expert_reference(mu_d.double().numpy(), lv_d.double().numpy()),
        safety=expert_reference(mu_s.double().numpy(), lv_s.double().numpy()),
    )
    kls = {s.id: step_kls(s, models.dynamics, models.safety, reference, lo, hi, w) for s in training.held_out_sessions}
    experts = training.held_out_expert_sessions
    # Without held-out novices (a population of experts only), the held-out
    # experts' own worst steps set zero marks.
    novices = [s for s in training.held_out_sessions if not s.expert] or experts
    dynamic = display_calibration(
        np.concatenate([kls[s.id].dynamic for s in experts]), np.concatenate([kls[s.id].dynamic for s in novices])
    )
    safety = display_calibration(
        np.concatenate([kls[s.id].safety for s in experts]), np.concatenate([kls[s.id].safety for s in novices])
    )
    return Calibration(reference, dynamic, safety, kls)
