"""The evaluate job: the held-out operators' session scores and the
validation figures (AUROC, Spearman ρ), and the report of them."""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .calibrate import Calibration
from .data import FloatArray, TrainingData
from .scoring import display


@dataclass(frozen=True)
class SessionScore:
    """One held-out session's scores (a row of ``evaluation.json``)."""

    session: str
    operator: str
    expert: bool
    rubric: float
    dynamic: float  # mean display score over its points, 0–100
    safety: float
    learned: float  # the mean of dynamic and safety


@dataclass(frozen=True)
class Validation:
    """The validation figures on held-out operators (the manifest's
    ``validation``, in this order)."""

    held_out_sessions: int
    held_out_experts: int
    auroc: float
    auroc_dynamic: float
    auroc_safety: float
    spearman: float
    held_out_expert_mean_dynamic: float
    held_out_expert_mean_safety: float
    novice_median_dynamic: float
    novice_median_safety: float


@dataclass(frozen=True)
class Evaluation:
    """The evaluate job's output."""

    sessions: list[SessionScore]
    validation: Validation


def auroc(scores: Sequence[float], labels: Sequence[bool]) -> float:
    """Area under the ROC curve: the probability that a random positive
    scores above a random negative (ties count half)."""
    pos = [s for s, positive in zip(scores, labels, strict=True) if positive]
    neg = [s for s, positive in zip(scores, labels, strict=True) if not positive]
    if not pos or not neg:
        return float("nan")
    wins = sum((p > n) + 0.5 * (p == n) for p in pos for n in neg)
    return wins / (len(pos) * len(neg))


def ranks(values: Sequence[float]) -> FloatArray:
    """1-based ranks, ties given their mean rank."""
    v = np.asarray(values, dtype=float)
    order = np.argsort(v, kind="mergesort")
    r = np.empty(len(v))
    i = 0
    while i < len(v):
        j = i
        while j + 1 < len(v) and v[order[j + 1]] == v[order[i]]:
            j += 1
        r[order[i : j + 1]] = (i + j) / 2.0 + 1.0
        i = j + 1
    return r


def spearman(a: Sequence[float], b: Sequence[float]) -> float:
    ra, rb = ranks(a), ranks(b)
    ra, rb = ra - ra.mean(), rb - rb.mean()
    den = np.sqrt((ra**2).sum() * (rb**2).sum())
    return float((ra * rb).sum() / den) if den > 0 else float("nan")


def evaluate(training: TrainingData, calibration: Calibration) -> Evaluation:
    rows = []
    for s in training.held_out_sessions:
        kls = calibration.step_kls[s.id]
        d = display(kls.dynamic, calibration.dynamic).mean()
        f = display(kls.safety, calibration.safety).mean()
        rows.append(SessionScore(s.id, s.trainee, s.expert, s.score, float(d), float(f), float((d + f) / 2)))
    labels = [r.expert for r in rows]
    validation = Validation(
        held_out_sessions=len(rows),
        held_out_experts=int(sum(labels)),
        auroc=auroc([r.learned for r in rows], labels),
        auroc_dynamic=auroc([r.dynamic for r in rows], labels),
        auroc_safety=auroc([r.safety for r in rows], labels),
        spearman=spearman([r.learned for r in rows], [r.rubric for r in rows]),
        held_out_expert_mean_dynamic=float(np.mean([r.dynamic for r in rows if r.expert])),
        held_out_expert_mean_safety=float(np.mean([r.safety for r in rows if r.expert])),
        novice_median_dynamic=float(np.median([r.dynamic for r in rows if not r.expert])),
        novice_median_safety=float(np.median([r.safety for r in rows if not r.expert])),
    )
    return Evaluation(rows, validation)


def write_report(out: str, training: TrainingData, calibration: Calibration, evaluation: Evaluation) -> None:
    """``evaluation.json``, ``evaluation.md`` and ``step_kl.svg`` in ``out``."""
    validation = dataclasses.asdict(evaluation.validation)
    rows = [dataclasses.asdict(r) for r in evaluation.sessions]
    with open(os.path.join(out, "evaluation.json"), "w") as f:
        json.dump({"validation": validation, "sessions": rows}, f, indent=1)
    lines = [
        "# Validation on held-out operators (written by `make models`)",
        "",
        "| figure | value |",
        "|---|---|",
    ]
    for k, v in validation.items():
        lines.append(f"| {k} | {v:.3f} |" if isinstance(v, float) else f"| {k} | {v} |")
    lines += [
        "",
        "| session | operator | expert | rubric | dynamic | safety | learned |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in sorted(evaluation.sessions, key=lambda r: -r.learned):
        lines.append(
            f"| {r.session} | {r.operator} | {r.expert} | {r.rubric:.0f} | "
            f"{r.dynamic:.1f} | {r.safety:.1f} | {r.learned:.1f} |"
        )
    lines += ["", "Per-step dynamic KL to p_E, experts vs novices: `step_kl.svg`."]
    with open(os.path.join(out, "evaluation.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    held = training.held_out_sessions
    expert = np.concatenate([calibration.step_kls[s.id].dynamic for s in held if s.expert])
    novice = np.concatenate([calibration.step_kls[s.id].dynamic for s in held if not s.expert])
    with open(os.path.join(out, "step_kl.svg"), "w") as f:
        f.write(histogram_svg(expert, novice))


def histogram_svg(a: FloatArray, b: FloatArray, bins: int = 40) -> str:
    """Two overlaid histograms of log10(KL), as a small SVG."""
    la, lb = np.log10(np.maximum(a, 1e-6)), np.log10(np.maximum(b, 1e-6))
    lo, hi = min(la.min(), lb.min()), max(la.max(), lb.max()) + 1e-9
    edges = np.linspace(lo, hi, bins + 1)
    ha = np.histogram(la, edges)[0] / max(len(la), 1)
    hb = np.histogram(lb, edges)[0] / max(len(lb), 1)
    top = max(ha.max(), hb.max(), 1e-9)
    width, height, bar = 640, 240, 640 / bins
    parts = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height + 40}">',
        f'<text x="8" y="16" font-size="12">per-step dynamic KL to p_E (log10, {lo:.1f} … {hi:.1f}); '
        "blue: held-out experts, red: novices</text>",
    ]
    for k in range(bins):
        for h, color in ((ha[k], "#2060c0"), (hb[k], "#c03020")):
            y = height * h / top
            parts.append(
                f'<rect x="{k * bar:.1f}" y="{height + 20 - y:.1f}" width="{bar - 1:.1f}" '
                f'height="{y:.1f}" fill="{color}" fill-opacity="0.5"/>'
            )
    parts.append("</svg>")
    return "\n".join(parts) + "\n"
