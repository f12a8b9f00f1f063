"""Reading sessions in the Vortex wide layout and turning them into the
scorer's features, exactly as the Rust side does (``src/score/features.rs``).
"""

import csv
import hashlib
from dataclasses import dataclass, field

import numpy as np

SESSION_ID = "Session id"
TIME_STEP = "Time Step"
TRAINEE_ID = "Trainee id"
SCORE = "Current trainee score at that time"

DYNAMIC_FEATURES = [
    "Engine Average Power",
    "Engine Torque Average",
    "Fuel Consumption Rate Average",
]
SAFETY_FEATURES = [
    "Number of poles touched",
    "Number of poles that fell over",
    "Number of tennis balls knocked over by operator",
    "Number of equipment collisions",
    "Collisions with environment",
]
EXPERT_ABOVE = -25.0


@dataclass
class Session:
    """One session: sample times (s) and the metrics the scorer reads."""

    id: str
    trainee: str
    score: float  # the file's total (sum of the score deltas)
    times: np.ndarray  # (n,)
    dynamic: np.ndarray  # (n, 3) raw, in %
    safety: np.ndarray  # (n, 5) cumulative counters
    resampled: dict = field(default_factory=dict)

    @property
    def expert(self) -> bool:
        return self.score > EXPERT_ABOVE


def read_wide(path: str) -> tuple[list[Session], str]:
    """Sessions of a wide CSV and the SHA-256 of the file (the training
    data's fingerprint). Each session's trainee is its ``Trainee id`` when
    the file has one (excaval's export), else the session itself."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            digest.update(chunk)
    rows: dict[str, list[dict]] = {}
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        missing = [c for c in [SESSION_ID, TIME_STEP, *DYNAMIC_FEATURES, *SAFETY_FEATURES]
                   if c not in (reader.fieldnames or [])]
        if missing:
            raise ValueError(f"{path}: missing required column(s): {', '.join(missing)}")
        for line, r in enumerate(reader, start=2):
            sid = r[SESSION_ID].strip()
            if not sid:
                raise ValueError(f"{path}:{line}: empty session id")
            rows.setdefault(sid, []).append(r)
    sessions = []
    for sid, rs in rows.items():
        times = np.array([float(r[TIME_STEP]) for r in rs])
        if np.any(np.diff(times) <= 0):
            raise ValueError(f"{path}: session {sid}: time steps do not increase")
        score = sum(float(r[SCORE]) for r in rs) if SCORE in rs[0] else float("nan")
        trainee = (rs[0].get(TRAINEE_ID) or "").strip() or f"vortex-{sid}"
        dyn = np.array([[float(r[c]) for c in DYNAMIC_FEATURES] for r in rs])
        saf = np.array([[float(r[c]) for c in SAFETY_FEATURES] for r in rs])
        if not (np.isfinite(dyn).all() and np.isfinite(saf).all()):
            raise ValueError(f"{path}: session {sid}: non-finite values")
        sessions.append(Session(sid, trainee, score, times, dyn, saf))
    return sessions, digest.hexdigest()


def resample(times: np.ndarray, values: np.ndarray, rate_hz: float) -> np.ndarray:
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


def window_at(points: np.ndarray, end: int, window: int) -> np.ndarray:
    """The ``window`` points ending at index ``end`` (inclusive), the first
    point repeated in front while the session is shorter than a window."""
    idx = np.clip(np.arange(end - window + 1, end + 1), 0, None)
    return points[idx]


def safety_at(counters: np.ndarray, end: int, window: int) -> np.ndarray:
    """Infractions of each type within the window ending at ``end``: the
    counter's rise over it (counters are 0 before the session starts)."""
    before = counters[end - window] if end - window >= 0 else np.zeros(counters.shape[1])
    return counters[end] - before


def normalise(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Min–max with the training statistics (a constant feature maps to 0)."""
    span = np.where(hi > lo, hi - lo, 1.0)
    return (x - lo) / span


def split_by_operator(sessions: list[Session], n_train: int, seed: int):
    """Expert operators: ``n_train`` of them (a seeded draw) for training,
    the others held out. An operator is an expert when all its sessions
    are. Returns (train operators, held-out expert operators)."""
    by_op: dict[str, list[Session]] = {}
    for s in sessions:
        by_op.setdefault(s.trainee, []).append(s)
    experts = sorted(op for op, ss in by_op.items() if all(s.expert for s in ss))
    rng = np.random.default_rng(seed)
    order = list(rng.permutation(len(experts)))
    train = sorted(experts[i] for i in order[:n_train])
    held = sorted(experts[i] for i in order[n_train:])
    return train, held
