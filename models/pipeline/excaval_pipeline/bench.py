"""PyTorch eager timing of the work the Rust scorer does per point — both
encoders, and the dynamics decoder when the models score by prediction
error — on the windows the Rust scorer benchmark wrote (``benches/scorer.rs`` calls this between its own rounds):
one point at a time (what streaming does) and all points in one batch.
Prints one JSON object: seconds per point for each."""

import json
import sys
import time

import torch

from .nets import DynamicsVAE, SafetyVAE


def main() -> None:
    windows_file, models = sys.argv[1], sys.argv[2]
    torch.set_num_threads(1)
    with open(f"{models}/manifest.json") as f:
        m = json.load(f)
    with open(windows_file) as f:
        w = json.load(f)
    dyn = DynamicsVAE(
        features=len(m["dynamics"]["features"]), hidden=m["dynamics"]["hidden"], latent=m["dynamics"]["latent"]
    )
    dyn.load_state_dict(torch.load(f"{models}/dynamics_vae.pt"))
    safe = SafetyVAE(latent=m["safety"]["latent"])
    safe.load_state_dict(torch.load(f"{models}/safety_vae.pt"))
    dyn.eval()
    safe.eval()
    n = len(w["counts"]) // len(m["safety"]["features"])
    xd = torch.tensor(w["windows"], dtype=torch.float32).reshape(n, m["window"], -1)
    xs = torch.tensor(w["counts"], dtype=torch.float32).reshape(n, -1)
    decodes = m["dynamics"]["score"] == "prediction_error"
    steps = m["window"]

    def score(x: torch.Tensor, c: torch.Tensor) -> None:
        mu, _ = dyn.encode(x)
        safe.encode(c)
        if decodes:
            dyn.decode(mu, torch.zeros(len(x), x.shape[2]), steps)

    with torch.no_grad():
        score(xd[:1], xs[:1])  # warm up
        t0 = time.perf_counter()
        for i in range(n):
            score(xd[i : i + 1], xs[i : i + 1])
        one = (time.perf_counter() - t0) / n
        t0 = time.perf_counter()
        score(xd, xs)
        batch = (time.perf_counter() - t0) / n
    print(json.dumps({"points": n, "per_point_single": one, "per_point_batched": batch}))


if __name__ == "__main__":
    main()
