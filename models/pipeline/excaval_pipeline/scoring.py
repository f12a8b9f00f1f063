"""Scoring as the Rust side does it (``src/score/gauss.rs``,
``src/score/mod.rs``): the expert reference p_E, the closed-form KL of a
posterior to it, per step, and the 0–100 display score."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from . import data
from .data import FloatArray, ResampledSession
from .nets import DynamicsVAE, SafetyVAE


@dataclass(frozen=True)
class Gaussian:
    mean: FloatArray  # (k,)
    cov: FloatArray  # (k, k)


@dataclass(frozen=True)
class ExpertReference:
    """p_E of each model."""

    dynamic: Gaussian
    safety: Gaussian


@dataclass(frozen=True)
class DisplayCalibration:
    """The display score is 100 at or below ``kl_full``, 0 at or above
    ``kl_zero``, linear between."""

    kl_full: float
    kl_zero: float


@dataclass(frozen=True)
class StepKLs:
    """A session's per-step (resampled point) measure of each model: the
    dynamic score's (KL or prediction error) and the safety KL; with a
    dynamics ensemble, ``dynamic`` is its first member's and
    ``dynamic_members`` the further members' KLs, each to its own p_E."""

    dynamic: FloatArray
    safety: FloatArray
    dynamic_members: tuple[FloatArray, ...] = ()

    def dynamic_measure(self) -> FloatArray:
        """The ensemble's per-step dynamic measure: the members' mean (the
        Rust ``StepScore::kl_dynamic``)."""
        mean: FloatArray = np.mean([self.dynamic, *self.dynamic_members], axis=0)
        return mean


@dataclass(frozen=True)
class Member:
    """What scoring needs of a further member of the dynamics ensemble:
    its model, its p_E and its display calibration."""

    model: DynamicsVAE
    reference: Gaussian
    calibration: DisplayCalibration


def expert_reference(mu: FloatArray, logvar: FloatArray, ridge: float = 1e-6) -> Gaussian:
    """p_E: the Gaussian moment-matched to the mixture of the training
    experts' posteriors N(μ_i, diag σ_i²): mean of μ, covariance the mean
    σ² plus the covariance of μ (plus a ridge to keep it invertible)."""
    m = mu.mean(axis=0)
    d = mu - m
    cov = np.diag(np.exp(logvar).mean(axis=0)) + d.T @ d / len(mu)
    cov = cov + ridge * np.eye(len(m))
    return Gaussian(m, cov)


def kl_to_reference(mu: FloatArray, logvar: FloatArray, ref: Gaussian) -> FloatArray:
    """KL(N(μ, diag σ²) ‖ N(m, cov)) per row, closed form (float64)."""
    m, cov = ref.mean, ref.cov
    k = len(m)
    inv = np.linalg.inv(cov)
    _, logdet = np.linalg.slogdet(cov)
    var = np.exp(logvar)
    d = m - mu
    trace = var @ np.diag(inv)
    maha = np.einsum("ij,jk,ik->i", d, inv, d)
    kl: FloatArray = 0.5 * (trace + maha - k + logdet - logvar.sum(axis=1))
    return kl


def posterior_kl(mu: torch.Tensor, logvar: torch.Tensor, ref: Gaussian) -> FloatArray:
    """``kl_to_reference`` of an encoder's float32 outputs, in float64."""
    return kl_to_reference(mu.double().numpy(), logvar.double().numpy(), ref)


DYNAMIC_SCORES = data.DYNAMIC_SCORES


def prediction_errors(windows: FloatArray, predictions: FloatArray) -> FloatArray:
    """Per point t of one session: the mean squared difference between the
    window ending at t and the decoder's prediction made at point
    p = max(t − W, 0) of the points after it, over the n = min(t, W) points
    both cover (the last n rows of the window, the first n of the
    prediction); 0 at t = 0. As ``src/score/mod.rs`` computes it."""
    w = windows.shape[1]
    out = np.zeros(len(windows))
    for t in range(1, len(windows)):
        p, n = max(t - w, 0), min(t, w)
        out[t] = np.mean((windows[t, w - n :].astype(np.float64) - predictions[p, :n].astype(np.float64)) ** 2)
    return out


def step_kls(
    session: ResampledSession,
    dyn: DynamicsVAE,
    safe: SafetyVAE,
    ref: ExpertReference,
    lo: FloatArray,
    hi: FloatArray,
    window: int,
    safety_counts: str,
    dynamic_score: str = "kl",
    members: Sequence[tuple[DynamicsVAE, Gaussian]] = (),
) -> StepKLs:
    """Per-step (resampled point) measures of both models: the dynamic
    score's (`DYNAMIC_SCORES`) and the safety posterior's KL to the
    reference; and of each further dynamics ensemble member in
    ``members`` (model, its own reference), its KL, on the same windows."""
    xd = data.dynamic_windows([session], lo, hi, window)
    xs = data.safety_inputs([session], window, safety_counts)
    with torch.no_grad():
        mu_d, lv_d = dyn.encode(xd)
        mu_s, lv_s = safe.encode(xs)
        if dynamic_score == "prediction_error":
            pred = dyn.decode(mu_d, torch.zeros(len(xd), xd.shape[2]), window)
            dynamic = prediction_errors(xd.numpy(), pred.numpy())
        elif dynamic_score == "kl":
            dynamic = posterior_kl(mu_d, lv_d, ref.dynamic)
        else:
            raise SystemExit(f"unknown dynamic score {dynamic_score!r}: one of {', '.join(DYNAMIC_SCORES)}")
        further = tuple(posterior_kl(*m.encode(xd), r) for m, r in members)
    return StepKLs(dynamic, posterior_kl(mu_s, lv_s, ref.safety), further)


def dynamic_display(kls: StepKLs, first: DisplayCalibration, members: Sequence[DisplayCalibration]) -> FloatArray:
    """The ensemble's per-step dynamic display score: the mean of each
    member's display score of its own measure (``first`` calibrates
    ``kls.dynamic``, ``members`` the further members'), as
    ``src/score/mod.rs`` computes it."""
    scores = [display(kls.dynamic, first)]
    scores += [display(kl, cal) for kl, cal in zip(kls.dynamic_members, members, strict=True)]
    mean: FloatArray = np.mean(scores, axis=0)
    return mean


def display(kl: FloatArray, cal: DisplayCalibration) -> FloatArray:
    """0–100: 100 at or below ``kl_full``, 0 at or above ``kl_zero``,
    linear between."""
    full, zero = cal.kl_full, cal.kl_zero
    score: FloatArray = 100.0 * np.clip((zero - kl) / (zero - full), 0.0, 1.0)
    return score


# What the display calibration's marks mean, in terms of the tune split
# (the manifest's ``calibration.meaning``; `display_calibration`).
CALIBRATION_MEANING = {
    "100": "at or below the 75th percentile of the tune split's expert per-step measures "
    "(the KL, or the dynamic prediction error): three in four expert steps score 100",
    "80": "a fifth of the way from that measure to the 0 mark",
    "0": "at or above the median of the tune split's non-expert steps worse than the 100 mark: a clearly off step",
}


def display_calibration(expert_kl: FloatArray, novice_kl: FloatArray) -> DisplayCalibration:
    """Display calibration from the tune split's per-step KLs
    (``CALIBRATION_MEANING``): full marks up to the 75th percentile of the
    experts' steps; zero at the median of the novices' steps that are worse
    than that (what a clearly off step looks like), never closer than 1e-3
    above it."""
    full = float(np.percentile(expert_kl, 75))
    worse = novice_kl[novice_kl > full]
    zero = float(np.median(worse)) if len(worse) else 2.0 * full
    zero = max(zero, full + 1e-3)
    return DisplayCalibration(full, zero)
