"""Command line: ``python -m excaval_pipeline train --data FILE.csv --out DIR``."""

import argparse
import json
import logging

from .pipeline import DEFAULTS, PAPER, run


def main() -> None:
    ap = argparse.ArgumentParser(prog="excaval_pipeline", description=__doc__)
    sub = ap.add_subparsers(dest="command", required=True)
    t = sub.add_parser("train", help="train both VAEs and export them")
    t.add_argument("--data", required=True, help="sessions in the Vortex wide layout")
    t.add_argument("--out", required=True, help="folder for the models and the manifest")
    t.add_argument("--paper-settings", action="store_true",
                   help="Adam lr 1e-4, batch 8, 1000 epochs, no early stop (the paper's)")
    for k, v in DEFAULTS.items():
        t.add_argument("--" + k.replace("_", "-"), type=type(v), default=None)
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    settings = dict(DEFAULTS)
    if args.paper_settings:
        settings.update(PAPER)
    for k in DEFAULTS:
        v = getattr(args, k)
        if v is not None:
            settings[k] = v
    manifest = run(args.data, args.out, settings)
    print(json.dumps(manifest["validation"], indent=1))


if __name__ == "__main__":
    main()
