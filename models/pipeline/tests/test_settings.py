"""The typed settings: built from the command line as before, recorded in
the manifest as before."""

from __future__ import annotations

import dataclasses
import json

from excaval_pipeline.__main__ import parser, settings_from
from excaval_pipeline.settings import TrainSettings

REQUIRED = ["train", "--data", "sessions.csv", "--out", "models"]


def test_flags_override_the_defaults_with_their_types() -> None:
    s = settings_from(
        parser().parse_args([*REQUIRED, "--lr", "0.01", "--val-teacher-forcing", "1", "--beta-safety", "2"])
    )
    assert s == TrainSettings(lr=0.01, val_teacher_forcing=1, beta_safety=2.0)
    assert type(s.beta_safety) is float
    assert type(s.val_teacher_forcing) is int


def test_paper_settings_then_the_flags_given() -> None:
    s = settings_from(parser().parse_args([*REQUIRED, "--paper-settings", "--epochs", "5"]))
    assert s == dataclasses.replace(TrainSettings(), lr=1e-4, batch=8, epochs=5, patience=1000, teacher_forcing=1.0)


def test_the_manifest_records_the_defaults_in_their_order() -> None:
    # The dict the pipeline used before the dataclass, key order and JSON
    # types included: the committed manifest has exactly this (up to the keys
    # added since, at the end).
    before = {
        "seed": 7,
        "features": "pace_dial",
        "dynamic_score": "kl",
        "decoder_first_point": 0,
        "safety_counts": "session",
        "reference": "expert",
        "sample_rate_hz": 1.0,
        "window": 32,
        "hidden": 32,
        "dyn_latent": 8,
        "safe_latent": 2,
        "lr": 1e-3,
        "batch": 32,
        "epochs": 400,
        "patience": 40,
        "beta_dynamics": 0.01,
        "free_bits_dynamics": 0.5,
        "beta_safety": 0.01,
        "val_teacher_forcing": 0,
        "teacher_forcing": 0.0,
        "normalisation": "standard",
        # Since session 28, after the keys the committed manifest has.
        "dynamics_candidates": 1,
        "dynamics_members": 1,
        # Since session 40.
        "pace": "running",
        "pace_cap": "none",
    }
    assert json.dumps(dataclasses.asdict(TrainSettings()), indent=1) == json.dumps(before, indent=1)
