"""The select job: of the dynamics VAE's candidate initialisations (all
trained and calibrated alike), keep the ``dynamics_members`` with the best
dynamic AUROC on the tune split, best first.

Why (models/README.md, "Session 28"): with five expert operators to learn
from, the initialisation alone decides whether the latent's geometry sees
skill — five initialisations on one split read held-out dynamic AUROC
0.50–0.94 — and the tune split tells them apart (its dynamic AUROC 0.33–0.94,
in the same order). The tune split already sets the early stop and the
display calibration; the test split and the held-out populations stay
untouched."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .calibrate import Calibration
from .data import TrainingData
from .evaluate import auroc
from .scoring import DisplayCalibration, Gaussian, Member, StepKLs, display
from .settings import TrainSettings
from .train import FitRecord, TrainedModels
from .train import Member as TrainedMember


@dataclass(frozen=True)
class Candidate:
    """One candidate initialisation, as the manifest records it."""

    seed: int
    best_epoch: int
    tune_auroc_dynamic: float  # expert vs other tune sessions, by its mean display score alone
    kept: bool


def tune_auroc(training: TrainingData, measure: list[np.ndarray], cal: DisplayCalibration) -> float:
    """The dynamic AUROC of one candidate on the tune split: each tune
    session's mean display score of the candidate's own measure and
    calibration, expert sessions against the others (NaN without both)."""
    scores = [float(display(m, cal).mean()) for m in measure]
    return auroc(scores, [s.expert for s in training.tune_sessions])


def select(
    training: TrainingData, models: TrainedModels, calibration: Calibration, settings: TrainSettings
) -> tuple[TrainedModels, Calibration, list[Candidate]]:
    """Keep the ``settings.dynamics_members`` candidates with the best tune
    dynamic AUROC (ties: the earlier seed), best first; the models and the
    calibration of the kept ones, and every candidate's record (empty with a
    single candidate, which is kept as it is)."""
    if settings.dynamics_candidates == 1:
        return models, calibration, []
    seeds = [settings.seed, *(m.seed for m in models.ensemble)]
    records: list[FitRecord] = [models.dynamics_record, *(m.record for m in models.ensemble)]
    nets = models.dynamics_models()
    refs: list[Gaussian] = [calibration.reference.dynamic, *(m.reference for m in calibration.ensemble)]
    cals: list[DisplayCalibration] = [calibration.dynamic, *(m.calibration for m in calibration.ensemble)]

    def measure_of(k: StepKLs, j: int) -> np.ndarray:
        return k.dynamic if j == 0 else k.dynamic_members[j - 1]

    tune = [
        tune_auroc(training, [measure_of(calibration.step_kls[s.id], j) for s in training.tune_sessions], cals[j])
        for j in range(len(nets))
    ]
    # NaN (a tune split without both classes) ranks last.
    order = sorted(range(len(nets)), key=lambda j: (-(tune[j] if np.isfinite(tune[j]) else -np.inf), j))
    kept = order[: settings.dynamics_members]
    first, rest = kept[0], kept[1:]
    chosen = TrainedModels(
        nets[first],
        models.safety,
        records[first],
        models.safety_record,
        tuple(TrainedMember(nets[j], records[j], seeds[j]) for j in rest),
    )
    step_kls = {
        sid: dataclasses.replace(k, dynamic=measure_of(k, first), dynamic_members=tuple(measure_of(k, j) for j in rest))
        for sid, k in calibration.step_kls.items()
    }
    narrowed = Calibration(
        dataclasses.replace(calibration.reference, dynamic=refs[first]),
        cals[first],
        calibration.safety,
        step_kls,
        tuple(Member(nets[j], refs[j], cals[j]) for j in rest),
    )
    candidates = [Candidate(seeds[j], records[j].best_epoch, tune[j], j in kept) for j in range(len(nets))]
    return chosen, narrowed, candidates
