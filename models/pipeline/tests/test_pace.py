"""The pace feature: goals per minute since the session began, running or
held from the course's last goal, and its optional cap by the dial
(`data.derive`, `data.dial_pace_cap`; mirrored by `src/score/manifest.rs`'s
`FeatureReader` and `src/score/features.rs`)."""

from __future__ import annotations

import numpy as np
import pytest

from excaval_pipeline import data


def test_pace_is_goals_per_minute_since_the_session_began_floored_at_a_minute() -> None:
    goals = np.array([[0.0, 1.0], [5.0, 2.0], [5.0, 3.0]])
    out = data.derive(goals, ["level", "per_minute"], 1.0 / 60.0)  # a point a minute
    assert out[:, 0].tolist() == [0.0, 5.0, 5.0]
    # Elapsed 0, 60 and 120 s: the first two read against the 60 s floor.
    assert out[:, 1].tolist() == [1.0, 2.0, 1.5]


def test_a_dial_cap_is_the_experts_95th_percentile_of_pace_per_dial_and_bounds_every_point() -> None:
    kinds, features = ["level", "per_minute", "level"], data.FEATURE_SETS["pace_dial"]

    # Two experts at 90 % and at 56 % of the dial, 1.8 and 1.4 goals/min
    # after their first window (2 points).
    def session(dial: float, pace: float) -> data.ResampledSession:
        pts = np.array([[30.0, 0.5, dial]] * 2 + [[30.0, pace, dial]] * 100)
        return data.ResampledSession("s", "t", -10.0, True, pts, np.zeros((102, 5)), pts)

    experts = [session(90.0, 1.8), session(56.0, 1.4)]
    cap = data.dial_pace_cap(experts, kinds, features, window=2)
    assert cap == pytest.approx(1.4 / 56.0)  # the faster per % of dial
    fast_low = data.cap_pace(session(56.0, 2.5), kinds, features, cap)
    assert fast_low.dynamic[:, 1].max() == pytest.approx(1.4)
    slow = data.cap_pace(session(90.0, 1.0), kinds, features, cap)
    assert slow.dynamic[:, 1].tolist() == session(90.0, 1.0).dynamic[:, 1].tolist()
    with pytest.raises(SystemExit, match="a pace cap needs"):
        data.pace_columns(["level", "level"], ["Engine Torque Average", "Engine RPM Average"])


def test_a_held_pace_keeps_its_rate_from_the_course_goals_to_the_end() -> None:
    # Goals at 0, 1, 2, 3 and 4 minutes: the course's 2 met at minute 2,
    # then two minutes of final path.
    goals = np.array([[0.0], [1.0], [2.0], [2.0], [2.0]])
    held = data.derive(goals, ["per_minute_held"], 1.0 / 60.0, course_goals=2.0)
    running = data.derive(goals, ["per_minute"], 1.0 / 60.0)
    assert held[:, 0].tolist() == [0.0, 1.0, 1.0, 1.0, 1.0]
    assert running[:, 0].tolist() == [0.0, 1.0, 1.0, 2.0 / 3.0, 0.5]
    # Short of the course's goals it runs.
    short = data.derive(goals, ["per_minute_held"], 1.0 / 60.0, course_goals=3.0)
    assert short.tolist() == running.tolist()
    with pytest.raises(ValueError, match="goal count"):
        data.derive(goals, ["per_minute_held"], 1.0 / 60.0)
    assert data.feature_kinds(data.FEATURE_SETS["pace_dial"], "held") == ["level", "per_minute_held", "level"]
