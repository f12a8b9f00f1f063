"""Scoring sessions with trained models and the validation figures."""

import numpy as np
import torch

from . import data
from .train import kl_to_reference


def auroc(scores, labels) -> float:
    """Area under the ROC curve: the probability that a random positive
    scores above a random negative (ties count half)."""
    pos = [s for s, l in zip(scores, labels) if l]
    neg = [s for s, l in zip(scores, labels) if not l]
    if not pos or not neg:
        return float("nan")
    wins = sum((p > n) + 0.5 * (p == n) for p in pos for n in neg)
    return wins / (len(pos) * len(neg))


def ranks(v):
    v = np.asarray(v, dtype=float)
    order = np.argsort(v, kind="mergesort")
    r = np.empty(len(v))
    i = 0
    while i < len(v):
        j = i
        while j + 1 < len(v) and v[order[j + 1]] == v[order[i]]:
            j += 1
        r[order[i: j + 1]] = (i + j) / 2.0 + 1.0
        i = j + 1
    return r


def spearman(a, b) -> float:
    ra, rb = ranks(a), ranks(b)
    ra, rb = ra - ra.mean(), rb - rb.mean()
    den = np.sqrt((ra ** 2).sum() * (rb ** 2).sum())
    return float((ra * rb).sum() / den) if den > 0 else float("nan")


def step_kls(session, dyn, safe, ref, lo, hi, window):
    """Per-step (resampled point) KL to p_E of both models."""
    pts = data.normalise(session.resampled["dynamic"], lo, hi)
    n = len(pts)
    xd = torch.tensor(np.array([data.window_at(pts, e, window) for e in range(n)]), dtype=torch.float32)
    c = session.resampled["safety"]
    xs = torch.tensor(np.array([data.safety_at(c, e, window) for e in range(n)]), dtype=torch.float32)
    with torch.no_grad():
        mu_d, lv_d = dyn.encode(xd)
        mu_s, lv_s = safe.encode(xs)
    kd = kl_to_reference(mu_d.double().numpy(), lv_d.double().numpy(), *ref["dynamic"])
    ks = kl_to_reference(mu_s.double().numpy(), lv_s.double().numpy(), *ref["safety"])
    return kd, ks


def display(kl, cal):
    """0–100: 100 at or below ``kl_full``, 0 at or above ``kl_zero``,
    linear between."""
    full, zero = cal["kl_full"], cal["kl_zero"]
    return 100.0 * np.clip((zero - kl) / (zero - full), 0.0, 1.0)


def calibrate(expert_kl: np.ndarray, novice_kl: np.ndarray) -> dict:
    """Display calibration from held-out per-step KLs: full marks up to the
    75th percentile of held-out experts' steps; zero at the median of the
    novices' steps that are worse than that (what a clearly off step looks
    like), never closer than 1e-3 above it."""
    full = float(np.percentile(expert_kl, 75))
    worse = novice_kl[novice_kl > full]
    zero = float(np.median(worse)) if len(worse) else 2.0 * full
    zero = max(zero, full + 1e-3)
    return {"kl_full": full, "kl_zero": zero}
