"""The data job: reading sessions in the Vortex wide layout, splitting them
by operator, resampling them to the model rate and the training experts'
normalisation; and the scorer's features, exactly as the Rust side computes
them (``src/score/features.rs``)."""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import logging
import os
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import torch

from .settings import TrainSettings

log = logging.getLogger("excaval_pipeline")

FloatArray = npt.NDArray[np.float64]

SESSION_ID = "Session id"
TIME_STEP = "Time Step"
TRAINEE_ID = "Trainee id"
SCORE = "Current trainee score at that time"

# The dynamics features of each configuration (``TrainSettings.features``):
# ``paper`` — the paper's three session-cumulative averages (they settle
# within a minute, so after it the window hardly moves); ``instant`` — the
# instantaneous engine quantities over the window (power W, torque N·m,
# speed rpm), what the engine does in those 32 s.
# ``pace`` — the session's average engine torque (%: the dial barely moves
# it, unlike power and fuel, which follow the engine-speed setting, a
# habit rather than a skill) and its pace, the goals met per minute so far
# (real experts finish in 3–4 minutes, real novices take 14–24).
# ``pace_dial`` — ``pace`` and the session's average engine speed (% of
# the rated speed, as Vortex records it): the dial is a habit, and the
# same hands move the functions faster at a higher setting (the pump's
# flow follows the engine speed), so pace and torque are compared with
# the experts' at the operator's own setting. Chosen on the tune split of
# session 13's population (tune AUROC 0.809 → 0.949, ρ 0.838 → 0.874,
# dynamic AUROC 0.54 → 0.86 against ``pace``; models/README.md).
FEATURE_SETS = {
    "paper": ["Engine Average Power", "Engine Torque Average", "Fuel Consumption Rate Average"],
    "instant": ["Current Engine Power", "Engine Torque", "Engine RPM (%)"],
    "pace": ["Engine Torque Average", "Exercise Number of goals met"],
    "pace_dial": ["Engine Torque Average", "Exercise Number of goals met", "Engine RPM Average"],
}
# How a dynamics feature is read from its metric (the manifest's
# ``dynamics.kinds``; `derive`): ``level`` — the metric's value;
# ``per_minute`` — a counter's rate since the session began, 60 · value /
# max(elapsed s, PER_MINUTE_FLOOR_S) (the floor keeps the first goals of
# a session from reading as a sprint); ``per_minute_held`` — the same rate,
# held from the point the counter reaches the course's goal count (the
# manifest's ``dynamics.course_goals``) to the session's end. Why held
# (``TrainSettings.pace``): a completed course's final path to the finish
# meets no goal, so a running rate falls there in every session, expert or
# not, and says nothing about the driving.
PER_MINUTE = {"Exercise Number of goals met"}
PER_MINUTE_FLOOR_S = 60.0
PACES = ("running", "held")


def feature_kinds(features: Sequence[str], pace: str = "running") -> list[str]:
    """The kind of each dynamics feature: ``per_minute`` for counters of
    progress (``per_minute_held`` with ``pace`` "held"), ``level`` for the
    rest."""
    if pace not in PACES:
        raise ValueError(f"unknown pace {pace!r}: one of {', '.join(PACES)}")
    rate = "per_minute_held" if pace == "held" else "per_minute"
    return [rate if f in PER_MINUTE else "level" for f in features]


DIAL = "Engine RPM Average"
PACE_CAPS = ("none", "dial")
# The train experts' pace per % of dial taken as the cap (`dial_pace_cap`).
PACE_CAP_PERCENTILE = 95.0


def dial_pace_cap(
    train: Sequence[ResampledSession], kinds: Sequence[str], features: Sequence[str], window: int
) -> float:
    """The cap of ``TrainSettings.pace_cap`` "dial", goals/min per % of the
    dial: the 95th percentile of the training experts' pace over their
    dial (`DIAL`) at their points after the first window. Why: the pump's
    flow, so the functions' speed, follows the engine speed, so the most a
    pace says of the driving at a setting is what the fastest experts reach
    there; above it a session is compared as if it drove at that pace."""
    jp, jd = pace_columns(kinds, features)
    ratios = np.concatenate(
        [
            s.dynamic[window:, jp] / s.dynamic[window:, jd]
            for s in train
            if len(s.dynamic) > window and (s.dynamic[window:, jd] > 0).all()
        ]
    )
    if ratios.size == 0:
        raise SystemExit("--pace-cap dial needs training experts longer than a window")
    return float(np.percentile(ratios, PACE_CAP_PERCENTILE))


def pace_columns(kinds: Sequence[str], features: Sequence[str]) -> tuple[int, int]:
    """The columns of the pace (the per-minute feature) and of the dial."""
    rates = [j for j, k in enumerate(kinds) if k != "level"]
    if len(rates) != 1 or DIAL not in features:
        raise SystemExit(f"a pace cap needs one per-minute feature and {DIAL!r} (features: {list(features)})")
    return rates[0], list(features).index(DIAL)


def cap_pace(s: ResampledSession, kinds: Sequence[str], features: Sequence[str], cap: float) -> ResampledSession:
    """The session with its pace at most ``cap`` × its dial at every point."""
    jp, jd = pace_columns(kinds, features)
    out = s.dynamic.copy()
    out[:, jp] = np.minimum(out[:, jp], cap * out[:, jd])
    return dataclasses.replace(s, dynamic=out)


def held_elapsed(values: FloatArray, elapsed: FloatArray, course_goals: float) -> FloatArray:
    """The elapsed time (s) a held rate divides by at each point: the
    point's own until ``values`` first reaches ``course_goals``, that
    point's from there on."""
    reached = np.flatnonzero(values >= course_goals)
    if reached.size == 0:
        return elapsed
    held: FloatArray = np.minimum(elapsed, elapsed[reached[0]])
    return held


def derive(points: FloatArray, kinds: Sequence[str], rate_hz: float, course_goals: float | None = None) -> FloatArray:
    """The dynamics features from their metrics at the model rate (`kinds`);
    the elapsed time of point k is k / rate (s), as the Rust side has it.
    A ``per_minute_held`` feature needs ``course_goals``."""
    out = points.copy()
    elapsed = np.arange(len(points)) / rate_hz
    for j, kind in enumerate(kinds):
        if kind == "per_minute":
            out[:, j] = 60.0 * points[:, j] / np.maximum(elapsed, PER_MINUTE_FLOOR_S)
        elif kind == "per_minute_held":
            if course_goals is None:
                raise ValueError("a held per-minute rate needs the course's goal count")
            held = held_elapsed(points[:, j], elapsed, course_goals)
            out[:, j] = 60.0 * points[:, j] / np.maximum(held, PER_MINUTE_FLOOR_S)
    return out


DYNAMIC_FEATURES = FEATURE_SETS["paper"]
SAFETY_FEATURES = [
    "Number of poles touched",
    "Number of poles that fell over",
    "Number of tennis balls knocked over by operator",
    "Number of equipment collisions",
    "Collisions with environment",
]
GOALS = "Exercise Number of goals met"
# The one expert rule (Rust: `Rubric::is_expert_session`; recorded in the
# manifest, which the Rust side checks against its rubric at load): a
# completed course with a rubric total above -25.
EXPERT_ABOVE = -25.0
EXPERT_RULE = {"requires_completion": True, "expert_above": EXPERT_ABOVE}


def is_expert(completed: bool, score: float) -> bool:
    """The expert rule: a completed course with a rubric total above -25."""
    return completed and score > EXPERT_ABOVE


@dataclass(frozen=True)
class Session:
    """One session as the file has it: sample times (s) and the metrics the
    scorer reads."""

    id: str
    trainee: str
    score: float  # the file's total (sum of the score deltas); NaN without a score column
    times: FloatArray  # (n,)
    dynamic: FloatArray  # (n, 3) raw, in the features' units
    safety: FloatArray  # (n, 5) cumulative counters
    completed: bool  # reached the course's goal count (see `read_wide`)

    @property
    def expert(self) -> bool:
        return is_expert(self.completed, self.score)


@dataclass(frozen=True)
class ResampledSession:
    """A session at the model rate: what every later job reads."""

    id: str
    trainee: str
    score: float
    expert: bool
    dynamic: FloatArray  # (points, features) the dynamics features (`derive`)
    safety: FloatArray  # (points, 5) cumulative counters
    metrics: FloatArray  # (points, features) the metrics they derive from, as the file has them


@dataclass(frozen=True)
class TrainingData:
    """The data job's output: the sessions split by operator and the
    training experts' statistics (from the train split alone)."""

    source: str  # the data file's name, as the manifest records it
    fingerprint: str  # SHA-256 of the data file
    dynamic_features: list[str]  # the configuration's (`FEATURE_SETS`)
    kinds: list[str]  # how each is derived (`feature_kinds`)
    course_goals: float | None  # the goals of a completed course (a held rate's; None without one)
    pace_cap: float | None  # goals/min per % of dial the pace is capped at (`dial_pace_cap`; None: no cap)
    sessions: list[ResampledSession]  # all of them, in file order
    splits: Splits
    train_sessions: list[ResampledSession]  # the train operators' expert sessions: fit, p_E, normalisation
    tune_sessions: list[ResampledSession]  # every tune session: early stopping (experts), calibration
    test_sessions: list[ResampledSession]  # every test session: every reported figure
    feature_min: FloatArray  # the values the dynamics features map to 0 and to 1
    feature_max: FloatArray  # (`feature_scale`), from the training experts' points
    expert_range: list[list[float]]  # per dynamics feature: training experts' 5th–95th percentile


def read_wide(path: str, dynamic_features: Sequence[str] = DYNAMIC_FEATURES) -> tuple[list[Session], str]:
    """Sessions of a wide CSV and the SHA-256 of the file (the training
    data's fingerprint). Each session's trainee is its ``Trainee id`` when
    the file has one (excaval's export), else the session itself. A file has
    no status column; its sessions are of one exercise, so a session
    completed when it reached the most goals any session of the file reached
    (as `vortex::completed` in Rust); without a goals column every session
    counts as completed."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            digest.update(chunk)
    rows: dict[str, list[dict[str, str]]] = {}
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        missing = [
            c
            for c in [SESSION_ID, TIME_STEP, *dynamic_features, *SAFETY_FEATURES]
            if c not in (reader.fieldnames or [])
        ]
        if missing:
            raise ValueError(f"{path}: missing required column(s): {', '.join(missing)}")
        for line, r in enumerate(reader, start=2):
            sid = r[SESSION_ID].strip()
            if not sid:
                raise ValueError(f"{path}:{line}: empty session id")
            rows.setdefault(sid, []).append(r)
    finals = {sid: float(rs[-1][GOALS]) if GOALS in rs[-1] else None for sid, rs in rows.items()}
    known = [g for g in finals.values() if g is not None]
    course = max(known) if known else None
    sessions = []
    for sid, rs in rows.items():
        times = np.array([float(r[TIME_STEP]) for r in rs])
        if np.any(np.diff(times) <= 0):
            raise ValueError(f"{path}: session {sid}: time steps do not increase")
        score = sum(float(r[SCORE]) for r in rs) if SCORE in rs[0] else float("nan")
        trainee = (rs[0].get(TRAINEE_ID) or "").strip() or f"vortex-{sid}"
        dyn = np.array([[float(r[c]) for c in dynamic_features] for r in rs])
        saf = np.array([[float(r[c]) for c in SAFETY_FEATURES] for r in rs])
        if not (np.isfinite(dyn).all() and np.isfinite(saf).all()):
            raise ValueError(f"{path}: session {sid}: non-finite values")
        goals = finals[sid]
        completed = course is None or goals is None or (course >= 1.0 and goals >= course)
        sessions.append(Session(sid, trainee, score, times, dyn, saf, completed))
    return sessions, digest.hexdigest()


def resample(times: FloatArray, values: FloatArray, rate_hz: float) -> FloatArray:
    """Sample-and-hold to ``rate_hz``, as ``src/resample.rs``: a point every
    1/rate s from the first sample's time to the last's (grid time computed
    as ``t0 + k * period``), each taking the latest sample at or before it."""
    period = 1.0 / rate_hz
    t0 = times[0]
    out = []
    j = 0
    k = 0
    n = len(times)
    while True:
        g = t0 + k * period
        if g > times[-1]:
            break
        while j + 1 < n and times[j + 1] <= g:
            j += 1
        out.append(values[j])
        k += 1
    return np.array(out)


def resample_session(
    s: Session, rate_hz: float, kinds: Sequence[str] | None = None, course_goals: float | None = None
) -> ResampledSession:
    """The session at the model rate, its dynamics features derived by
    ``kinds`` (all ``level`` when None; `derive`)."""
    dynamic = resample(s.times, s.dynamic, rate_hz)
    return ResampledSession(
        s.id,
        s.trainee,
        s.score,
        s.expert,
        derive(dynamic, kinds or ["level"] * dynamic.shape[1], rate_hz, course_goals),
        resample(s.times, s.safety, rate_hz),
        dynamic,
    )


def window_at(points: FloatArray, end: int, window: int) -> FloatArray:
    """The ``window`` points ending at index ``end`` (inclusive), the first
    point repeated in front while the session is shorter than a window."""
    idx = np.clip(np.arange(end - window + 1, end + 1), 0, None)
    return points[idx]


# What the safety input counts (``TrainSettings.safety_counts``, the
# manifest's ``safety.counts``): ``session`` — each counter as Vortex records
# it, the infractions since the session began (the paper's input, and what
# the rubric deducts for: an infraction is never forgiven, however long the
# session); ``window`` — the counter's rise over the last window (a long
# session's sparse infractions leave most windows clean).
SAFETY_COUNTS = ("session", "window")
# What the dynamic score can measure (``TrainSettings.dynamic_score``, the
# manifest's ``dynamics.score``; `scoring.step_kls`).
DYNAMIC_SCORES = ("prediction_error", "kl")


def safety_at(counters: FloatArray, end: int, window: int, counts: str = "session") -> FloatArray:
    """Infractions of each type at the point ``end``: since the session
    began (``session``) or within the window ending there (``window``: the
    counter's rise over it; counters are 0 before the session starts)."""
    if counts == "session":
        now: FloatArray = counters[end].copy()
        return now
    if counts != "window":
        raise ValueError(f"unknown safety counts {counts!r}: one of {', '.join(SAFETY_COUNTS)}")
    before = counters[end - window] if end - window >= 0 else np.zeros(counters.shape[1])
    rise: FloatArray = counters[end] - before
    return rise


def normalise(x: FloatArray, lo: FloatArray, hi: FloatArray) -> FloatArray:
    """(x − lo) / (hi − lo) with the training statistics (`feature_scale`;
    a constant feature maps to 0)."""
    span = np.where(hi > lo, hi - lo, 1.0)
    scaled: FloatArray = (x - lo) / span
    return scaled


@dataclass(frozen=True)
class Splits:
    """Three disjoint sets of operators (trainees): ``train`` (the models
    are fitted on their expert sessions, p_E and the normalisation come from
    them), ``tune`` (early stopping and the display calibration) and
    ``test`` (every reported figure)."""

    seed: int
    train: list[str]
    tune: list[str]
    test: list[str]

    def of(self, trainee: str) -> str | None:
        """The split an operator is in, None when in none."""
        for name, ops in (("train", self.train), ("tune", self.tune), ("test", self.test)):
            if trainee in ops:
                return name
        return None


# Shares of the operators with an expert session (train, tune, test) and of
# the others (tune, test; training fits experts only, so none of them train).
EXPERT_SHARES = (0.4, 0.2, 0.4)
OTHER_SHARES = (0.0, 0.5, 0.5)


def deal(operators: Sequence[str], shares: tuple[float, float, float]) -> list[list[str]]:
    """Deal ``operators`` in order into three lists by ``shares``: each goes
    to the list furthest below its share of those dealt so far (ties to the
    earlier list), so every prefix is split as evenly as the shares allow."""
    out: list[list[str]] = [[], [], []]
    for k, op in enumerate(operators):
        deficit = [shares[i] * (k + 1) - len(out[i]) for i in range(3)]
        out[max(range(3), key=lambda i: (deficit[i], -i))].append(op)
    return out


def split_operators(sessions: Sequence[Session], seed: int) -> Splits:
    """The seeded three-way split by operator, stratified: operators with
    an expert session are ordered by how many they have (most first; a
    seeded shuffle orders equal counts) and dealt by ``EXPERT_SHARES``, the
    others shuffled and dealt by ``OTHER_SHARES``. Dealing in count order
    spreads the expert sessions over the splits as evenly as whole
    operators allow, so no split is left without experts by chance."""
    by_op: dict[str, list[Session]] = {}
    for s in sessions:
        by_op.setdefault(s.trainee, []).append(s)
    ops = sorted(by_op)
    rng = np.random.default_rng(seed)
    shuffled = [ops[i] for i in rng.permutation(len(ops))]
    experts = [op for op in shuffled if any(s.expert for s in by_op[op])]
    experts.sort(key=lambda op: -sum(s.expert for s in by_op[op]))  # stable: the shuffle breaks ties
    others = [op for op in shuffled if op not in experts]
    e, o = deal(experts, EXPERT_SHARES), deal(others, OTHER_SHARES)
    return Splits(seed, sorted(e[0] + o[0]), sorted(e[1] + o[1]), sorted(e[2] + o[2]))


# How the dynamics features are scaled (`TrainSettings.normalisation`).
NORMALISATIONS = ("standard", "minmax")


def feature_scale(pts: FloatArray, normalisation: str) -> tuple[FloatArray, FloatArray]:
    """The values each dynamics feature maps to 0 and to 1 (`normalise`,
    the manifest's ``dynamics.min`` and ``dynamics.max``), from the training
    experts' points: their mean and mean + one standard deviation
    (``standard``), or their minimum and maximum (``minmax``)."""
    if normalisation == "standard":
        mean: FloatArray = pts.mean(axis=0)
        return mean, mean + pts.std(axis=0)
    if normalisation == "minmax":
        return pts.min(axis=0), pts.max(axis=0)
    raise ValueError(f"unknown normalisation {normalisation!r}: one of {', '.join(NORMALISATIONS)}")


# What the test split should hold for its figures to mean something
# (issue #14): fewer is reported, not refused (small test data).
MIN_TEST_EXPERT_SESSIONS = 8
MIN_TEST_OTHER_SESSIONS = 20


def load(csv_path: str, settings: TrainSettings) -> TrainingData:
    """The data job: read, split by operator, resample, and the training
    experts' normalisation and ranges."""
    if settings.safety_counts not in SAFETY_COUNTS:
        raise SystemExit(f"unknown safety counts {settings.safety_counts!r}: one of {', '.join(SAFETY_COUNTS)}")
    if settings.dynamic_score not in DYNAMIC_SCORES:
        raise SystemExit(f"unknown dynamic score {settings.dynamic_score!r}: one of {', '.join(DYNAMIC_SCORES)}")
    if settings.dynamic_score == "prediction_error" and settings.decoder_first_point:
        # The scorer decodes from zeros (`src/score/prediction.rs`).
        raise SystemExit("--dynamic-score prediction_error needs --decoder-first-point 0")
    if settings.features not in FEATURE_SETS:
        raise SystemExit(f"unknown features {settings.features!r}: one of {', '.join(FEATURE_SETS)}")
    features = FEATURE_SETS[settings.features]
    if settings.pace not in PACES:
        raise SystemExit(f"unknown pace {settings.pace!r}: one of {', '.join(PACES)}")
    kinds = feature_kinds(features, settings.pace)
    raw, fingerprint = read_wide(csv_path, features)
    course_goals = None
    if "per_minute_held" in kinds:
        # The most goals any session met: the course's, as `read_wide`
        # judges completion.
        j = kinds.index("per_minute_held")
        course_goals = max(float(s.dynamic[-1, j]) for s in raw)
        if course_goals < 1.0:
            raise SystemExit("--pace held needs sessions that meet goals")
    splits = split_operators(raw, settings.seed)
    log.info("%d sessions; operators: train %s; tune %s; test %s", len(raw), splits.train, splits.tune, splits.test)
    sessions = [resample_session(s, settings.sample_rate_hz, kinds, course_goals) for s in raw]
    train = [s for s in sessions if s.trainee in splits.train and s.expert]
    if settings.pace_cap not in PACE_CAPS:
        raise SystemExit(f"unknown pace cap {settings.pace_cap!r}: one of {', '.join(PACE_CAPS)}")
    pace_cap = None
    if settings.pace_cap == "dial":
        pace_cap = dial_pace_cap(train, kinds, features, settings.window)
        sessions = [cap_pace(s, kinds, features, pace_cap) for s in sessions]
        train = [s for s in sessions if s.trainee in splits.train and s.expert]
    tune = [s for s in sessions if s.trainee in splits.tune]
    test = [s for s in sessions if s.trainee in splits.test]
    if not train or not any(s.expert for s in tune):
        raise SystemExit("need expert sessions both to train on and to tune with")
    n_exp = sum(s.expert for s in test)
    if n_exp < MIN_TEST_EXPERT_SESSIONS or len(test) - n_exp < MIN_TEST_OTHER_SESSIONS:
        log.warning(
            "the test split holds %d expert and %d other sessions (want at least %d and %d)",
            n_exp,
            len(test) - n_exp,
            MIN_TEST_EXPERT_SESSIONS,
            MIN_TEST_OTHER_SESSIONS,
        )
    pts = np.concatenate([s.dynamic for s in train])
    # Expert ranges for the explanations: 5th–95th percentile of the
    # training experts' points after their first window.
    w = settings.window
    late = np.concatenate([s.dynamic[w:] if len(s.dynamic) > w else s.dynamic for s in train])
    ranges = [[float(np.percentile(late[:, j], 5)), float(np.percentile(late[:, j], 95))] for j in range(late.shape[1])]
    if settings.normalisation not in NORMALISATIONS:
        raise SystemExit(f"unknown normalisation {settings.normalisation!r}: one of {', '.join(NORMALISATIONS)}")
    lo, hi = feature_scale(pts, settings.normalisation)
    return TrainingData(
        source=os.path.basename(csv_path),
        fingerprint=fingerprint,
        dynamic_features=features,
        kinds=kinds,
        course_goals=course_goals,
        pace_cap=pace_cap,
        sessions=sessions,
        splits=splits,
        train_sessions=train,
        tune_sessions=tune,
        test_sessions=test,
        feature_min=lo,
        feature_max=hi,
        expert_range=ranges,
    )


def _as_tensor(rows: list[FloatArray]) -> torch.Tensor:
    return torch.tensor(np.array(rows), dtype=torch.float32)


def dynamic_windows(sessions: Sequence[ResampledSession], lo: FloatArray, hi: FloatArray, window: int) -> torch.Tensor:
    """The normalised dynamics window at every point of every session
    (batch × window × 3): what the encoder scores."""
    xs = []
    for s in sessions:
        pts = normalise(s.dynamic, lo, hi)
        for e in range(len(pts)):
            xs.append(window_at(pts, e, window))
    return _as_tensor(xs)


def dynamic_training_windows(
    sessions: Sequence[ResampledSession], lo: FloatArray, hi: FloatArray, window: int
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(windows, each window's last point — the decoder's first input —, the
    next ``window`` points) at every point of every session that has the
    next ``window`` points: what the dynamics VAE trains on."""
    xs, firsts, ys = [], [], []
    for s in sessions:
        pts = normalise(s.dynamic, lo, hi)
        for e in range(len(pts) - window):
            xs.append(window_at(pts, e, window))
            firsts.append(pts[e])
            ys.append(pts[e + 1 : e + 1 + window])
    return _as_tensor(xs), _as_tensor(firsts), _as_tensor(ys)


def safety_inputs(sessions: Sequence[ResampledSession], window: int, counts: str) -> torch.Tensor:
    """The safety input (`safety_at`) at every point of every session
    (batch × 5)."""
    xs = []
    for s in sessions:
        for e in range(len(s.safety)):
            xs.append(safety_at(s.safety, e, window, counts))
    return _as_tensor(xs)
