"""The calibrate job: the expert reference p_E from the train split's
expert posteriors, and the display calibration from the tune split's
per-step KLs to it (never from the test split, which only checks it)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch

from . import data
from .data import FloatArray, TrainingData
from .scoring import (
    DisplayCalibration,
    ExpertReference,
    Gaussian,
    Member,
    StepKLs,
    display_calibration,
    dynamic_display,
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
    # The further members of the dynamics ensemble (`TrainedModels.ensemble`),
    # each with its own p_E and display calibration, fitted as the first's.
    ensemble: tuple[Member, ...] = ()

    def dynamic_display(self, kls: StepKLs) -> FloatArray:
        """A session's per-step dynamic display score (the ensemble's)."""
        return dynamic_display(kls, self.dynamic, [m.calibration for m in self.ensemble])


def reference_of(settings: TrainSettings, mu: torch.Tensor, logvar: torch.Tensor) -> Gaussian:
    """The reference of one model from its encoder's outputs on the train
    split's expert points: p_E, or the prior (``settings.reference``)."""
    if settings.reference == "prior":
        return standard(mu.shape[1])
    if settings.reference == "expert":
        return expert_reference(mu.double().numpy(), logvar.double().numpy())
    raise SystemExit(f"unknown reference {settings.reference!r}: one of {', '.join(REFERENCES)}")


def calibrate(training: TrainingData, models: TrainedModels, settings: TrainSettings) -> Calibration:
    if models.ensemble and settings.dynamic_score != "kl":
        raise SystemExit(
            "a dynamics ensemble scores by KL: dynamics_members or dynamics_candidates > 1 needs dynamic_score kl"
        )
    w = settings.window
    lo, hi = training.feature_min, training.feature_max
    xd = data.dynamic_windows(training.train_sessions, lo, hi, w)
    xs = data.safety_inputs(training.train_sessions, w, settings.safety_counts)
    with torch.no_grad():
        encoded = [m.encode(xd) for m in models.dynamics_models()]
        mu_s, lv_s = models.safety.encode(xs)
    refs = [reference_of(settings, mu, lv) for mu, lv in encoded]
    reference = ExpertReference(dynamic=refs[0], safety=reference_of(settings, mu_s, lv_s))
    scored = [*training.tune_sessions, *training.test_sessions]
    further = [m.model for m in models.ensemble]
    pairs = list(zip(further, refs[1:], strict=True))
    kls = {
        s.id: step_kls(
            s,
            models.dynamics,
            models.safety,
            reference,
            lo,
            hi,
            w,
            settings.safety_counts,
            settings.dynamic_score,
            pairs,
        )
        for s in scored
    }
    experts = [s for s in training.tune_sessions if s.expert]
    # Without tune novices (a population of experts only), the tune experts'
    # own worst steps set zero marks.
    novices = [s for s in training.tune_sessions if not s.expert] or experts

    def fitted(measure: Callable[[StepKLs], FloatArray]) -> DisplayCalibration:
        return display_calibration(
            np.concatenate([measure(kls[s.id]) for s in experts]), np.concatenate([measure(kls[s.id]) for s in novices])
        )

    def member(j: int) -> Callable[[StepKLs], FloatArray]:
        return lambda k: k.dynamic_members[j]

    # Each member calibrated on its own measure, as the first.
    ensemble = tuple(
        Member(m, ref, fitted(member(j))) for j, (m, ref) in enumerate(zip(further, refs[1:], strict=True))
    )
    return Calibration(reference, fitted(lambda k: k.dynamic), fitted(lambda k: k.safety), kls, ensemble)
