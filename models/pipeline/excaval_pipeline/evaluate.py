"""The evaluate job: the test split's session scores and the validation
figures (AUROC, Spearman ρ, mean display scores, each with a 95 % bootstrap
interval over operators; the calibration checked on the test split), and
the report of them."""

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
    """One test session's scores (a row of ``evaluation.json``)."""

    session: str
    operator: str
    expert: bool
    rubric: float
    dynamic: float  # mean display score over its points, 0–100
    safety: float
    learned: float  # the mean of dynamic and safety


@dataclass(frozen=True)
class Validation:
    """The validation figures on the test split (the manifest's
    ``validation``, in this order). ``*_ci``: 95 % percentile bootstrap
    interval over test operators (``BOOTSTRAP_DRAWS`` draws, seeded)."""

    test_operators: int
    test_sessions: int
    test_experts: int
    auroc: float
    auroc_ci: list[float]
    auroc_dynamic: float
    auroc_dynamic_ci: list[float]
    auroc_safety: float
    auroc_safety_ci: list[float]
    spearman: float
    spearman_ci: list[float]
    spearman_dynamic: float
    spearman_dynamic_ci: list[float]
    spearman_safety: float
    spearman_safety_ci: list[float]
    expert_mean_learned: float
    expert_mean_learned_ci: list[float]
    novice_mean_learned: float
    novice_mean_learned_ci: list[float]
    expert_mean_dynamic: float
    expert_mean_safety: float
    novice_mean_dynamic: float
    novice_mean_safety: float
    # The calibration checked where it was not fitted: the share of the test
    # experts' steps at 100 (the tune experts': 0.75 by construction) and of
    # the test novices' steps at 0, per model.
    test_expert_steps_full_dynamic: float
    test_expert_steps_full_safety: float
    test_novice_steps_zero_dynamic: float
    test_novice_steps_zero_safety: float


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


BOOTSTRAP_DRAWS = 2000


def figures(rows: Sequence[SessionScore]) -> dict[str, float]:
    """The bootstrapped figures of a set of sessions (NaN where undefined)."""
    labels = [r.expert for r in rows]
    rubric = [r.rubric for r in rows]

    def mean(v: list[float]) -> float:
        return float(np.mean(v)) if v else float("nan")

    return {
        "auroc": auroc([r.learned for r in rows], labels),
        "auroc_dynamic": auroc([r.dynamic for r in rows], labels),
        "auroc_safety": auroc([r.safety for r in rows], labels),
        "spearman": spearman([r.learned for r in rows], rubric),
        "spearman_dynamic": spearman([r.dynamic for r in rows], rubric),
        "spearman_safety": spearman([r.safety for r in rows], rubric),
        "expert_mean_learned": mean([r.learned for r in rows if r.expert]),
        "novice_mean_learned": mean([r.learned for r in rows if not r.expert]),
    }


def bootstrap(rows: Sequence[SessionScore], seed: int, draws: int = BOOTSTRAP_DRAWS) -> dict[str, list[float]]:
    """95 % percentile intervals of ``figures`` over operators: each draw
    takes as many operators as there are, with replacement, with all their
    sessions (sessions of one operator are not independent). Draws where a
    figure is undefined (one class missing) are left out of its interval."""
    by_op: dict[str, list[SessionScore]] = {}
    for r in rows:
        by_op.setdefault(r.operator, []).append(r)
    ops = sorted(by_op)
    rng = np.random.default_rng(seed)
    samples: dict[str, list[float]] = {}
    for _ in range(draws):
        pick = rng.integers(0, len(ops), len(ops))
        for k, v in figures([r for i in pick for r in by_op[ops[i]]]).items():
            if np.isfinite(v):
                samples.setdefault(k, []).append(v)
    return {
        k: [float(np.percentile(samples[k], 2.5)), float(np.percentile(samples[k], 97.5))]
        if k in samples
        else [float("nan"), float("nan")]
        for k in figures(rows)
    }


def evaluate(training: TrainingData, calibration: Calibration, seed: int) -> Evaluation:
    rows = []
    steps: dict[tuple[bool, str], list[FloatArray]] = {}
    for s in training.test_sessions:
        kls = calibration.step_kls[s.id]
        d_steps, f_steps = calibration.dynamic_display(kls), display(kls.safety, calibration.safety)
        steps.setdefault((s.expert, "dynamic"), []).append(d_steps)
        steps.setdefault((s.expert, "safety"), []).append(f_steps)
        d, f = d_steps.mean(), f_steps.mean()
        rows.append(SessionScore(s.id, s.trainee, s.expert, s.score, float(d), float(f), float((d + f) / 2)))
    fig, ci = figures(rows), bootstrap(rows, seed)

    def share(expert: bool, model: str, value: float) -> float:
        v = np.concatenate(steps.get((expert, model), [np.array([])]))
        return float(np.mean(v == value)) if len(v) else float("nan")

    def mean(v: list[float]) -> float:
        return float(np.mean(v)) if v else float("nan")

    validation = Validation(
        test_operators=len({r.operator for r in rows}),
        test_sessions=len(rows),
        test_experts=int(sum(r.expert for r in rows)),
        auroc=fig["auroc"],
        auroc_ci=ci["auroc"],
        auroc_dynamic=fig["auroc_dynamic"],
        auroc_dynamic_ci=ci["auroc_dynamic"],
        auroc_safety=fig["auroc_safety"],
        auroc_safety_ci=ci["auroc_safety"],
        spearman=fig["spearman"],
        spearman_ci=ci["spearman"],
        spearman_dynamic=fig["spearman_dynamic"],
        spearman_dynamic_ci=ci["spearman_dynamic"],
        spearman_safety=fig["spearman_safety"],
        spearman_safety_ci=ci["spearman_safety"],
        expert_mean_learned=fig["expert_mean_learned"],
        expert_mean_learned_ci=ci["expert_mean_learned"],
        novice_mean_learned=fig["novice_mean_learned"],
        novice_mean_learned_ci=ci["novice_mean_learned"],
        expert_mean_dynamic=mean([r.dynamic for r in rows if r.expert]),
        expert_mean_safety=mean([r.safety for r in rows if r.expert]),
        novice_mean_dynamic=mean([r.dynamic for r in rows if not r.expert]),
        novice_mean_safety=mean([r.safety for r in rows if not r.expert]),
        test_expert_steps_full_dynamic=share(True, "dynamic", 100.0),
        test_expert_steps_full_safety=share(True, "safety", 100.0),
        test_novice_steps_zero_dynamic=share(False, "dynamic", 0.0),
        test_novice_steps_zero_safety=share(False, "safety", 0.0),
    )
    return Evaluation(rows, validation)


def write_report(out: str, training: TrainingData, calibration: Calibration, evaluation: Evaluation) -> None:
    """``evaluation.json``, ``evaluation.md`` and ``step_kl.svg`` in ``out``."""
    validation = dataclasses.asdict(evaluation.validation)
    rows = [dataclasses.asdict(r) for r in evaluation.sessions]
    with open(os.path.join(out, "evaluation.json"), "w") as f:
        json.dump({"validation": validation, "sessions": rows}, f, indent=1)
    lines = [
        "# Validation on the test split (written by `make models`)",
        "",
        f"Operators: {len(training.splits.train)} train, {len(training.splits.tune)} tune, "
        f"{len(training.splits.test)} test (disjoint, seed {training.splits.seed}). "
        "Intervals: 95 % bootstrap over test operators.",
        "",
        "| figure | value |",
        "|---|---|",
    ]
    for k, v in validation.items():
        if isinstance(v, list):
            lines.append(f"| {k} | {v[0]:.3f} … {v[1]:.3f} |")
        else:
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
    held = training.test_sessions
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
        "blue: test experts, red: test novices</text>",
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
