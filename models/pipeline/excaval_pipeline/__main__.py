"""Command line: ``python -m excaval_pipeline train --data FILE.csv --out DIR``."""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import typing
from collections.abc import Sequence
from typing import Any

from .pipeline import run
from .settings import TrainSettings


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="excaval_pipeline", description=__doc__)
    sub = ap.add_subparsers(dest="command", required=True)
    t = sub.add_parser("train", help="train both VAEs and export them")
    t.add_argument("--data", required=True, help="sessions in the Vortex wide layout")
    t.add_argument("--out", required=True, help="folder for the models and the manifest")
    t.add_argument(
        "--paper-settings",
        action="store_true",
        help="Adam lr 1e-4, batch 8, 1000 epochs, no early stop (the paper's)",
    )
    # One flag per setting, parsed as the field's type; None (not given)
    # leaves the default, or the paper's value with --paper-settings.
    types = typing.get_type_hints(TrainSettings)
    for field in dataclasses.fields(TrainSettings):
        t.add_argument("--" + field.name.replace("_", "-"), type=types[field.name], default=None)
    return ap


def settings_from(args: argparse.Namespace) -> TrainSettings:
    """Ours, or the paper's with ``--paper-settings``; then each flag given."""
    base = TrainSettings().paper() if args.paper_settings else TrainSettings()
    given: dict[str, Any] = {
        f.name: getattr(args, f.name) for f in dataclasses.fields(TrainSettings) if getattr(args, f.name) is not None
    }
    return dataclasses.replace(base, **given)


def main(argv: Sequence[str] | None = None) -> None:
    args = parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    manifest = run(args.data, args.out, settings_from(args))
    print(json.dumps(manifest["validation"], indent=1))


if __name__ == "__main__":
    main()
