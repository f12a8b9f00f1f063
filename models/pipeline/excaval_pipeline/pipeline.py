"""The whole pipeline: read, split, train, reference, calibrate, evaluate,
export (ONNX, manifest, golden vectors, evaluation report)."""

import json
import logging
import os
import platform

import numpy as np
import onnx
import onnxruntime
import torch

from . import data
from .evaluate import auroc, calibrate, display, spearman, step_kls
from .nets import DynamicsDecoder, Encoder
from .train import expert_reference, prepare, seed_everything, train_dynamics, train_safety

log = logging.getLogger("excaval_pipeline")

DEFAULTS = {
    "seed": 7,
    "sample_rate_hz": 1.0,
    "window": 32,
    "hidden": 32,
    "dyn_latent": 8,
    "safe_latent": 2,
    "train_experts": 5,
    "lr": 1e-3,
    "batch": 32,
    "epochs": 400,
    "patience": 40,
    "beta_dynamics": 0.01,
    "beta_safety": 0.01,
    "val_teacher_forcing": 0,
    "teacher_forcing": 1.0,
}

# The paper's settings, for the comparison `--paper-settings` runs.
PAPER = {"lr": 1e-4, "batch": 8, "epochs": 1000, "patience": 1000, "teacher_forcing": 1.0}


def export_onnx(model, args, names_in, names_out, dynamic, path):
    torch.onnx.export(
        model, args, path, input_names=names_in, output_names=names_out,
        dynamic_axes=dynamic, opset_version=17, dynamo=False,
    )
    onnx.checker.check_model(onnx.load(path))


def ort_outputs(path, feeds):
    sess = onnxruntime.InferenceSession(path, providers=["CPUExecutionProvider"])
    return sess.run(None, {k: v.numpy() for k, v in feeds.items()})


def run(csv_path: str, out: str, settings: dict) -> dict:
    seed_everything(settings["seed"])
    gen = torch.Generator().manual_seed(settings["seed"])
    sessions, fingerprint = data.read_wide(csv_path)
    prepare(sessions, settings["sample_rate_hz"])
    train_ops, held_experts = data.split_by_operator(sessions, settings["train_experts"], settings["seed"])
    log.info("%d sessions; training experts %s; held-out experts %s", len(sessions), train_ops, held_experts)
    train_s = [s for s in sessions if s.trainee in train_ops]
    held_expert_s = [s for s in sessions if s.trainee in held_experts]
    held_s = [s for s in sessions if s.trainee not in train_ops]
    if not train_s or not held_expert_s:
        raise SystemExit("need expert sessions both to train on and to hold out")
    pts = np.concatenate([s.resampled["dynamic"] for s in train_s])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    w = settings["window"]

    dyn, dyn_rec = train_dynamics(train_s, held_expert_s, lo, hi, settings, gen)
    safe, safe_rec = train_safety(train_s, held_expert_s, settings, gen)
    dyn.eval()
    safe.eval()

    # p_E from the training experts' posteriors.
    from .train import dynamic_windows, safety_inputs
    xd, _, _ = dynamic_windows(train_s, lo, hi, w, False)
    xs = safety_inputs(train_s, w)
    with torch.no_grad():
        mu_d, lv_d = dyn.encode(xd)
        mu_s, lv_s = safe.encode(xs)
    ref = {
        "dynamic": expert_reference(mu_d.double().numpy(), lv_d.double().numpy()),
        "safety": expert_reference(mu_s.double().numpy(), lv_s.double().numpy()),
    }

    # Per-step KLs of every session; calibration on held-out operators.
    kls = {s.id: step_kls(s, dyn, safe, ref, lo, hi, w) for s in sessions}
    held_nov = [s for s in held_s if not s.expert]
    cal = {}
    for k, name in enumerate(["dynamic", "safety"]):
        e = np.concatenate([kls[s.id][k] for s in held_expert_s])
        n = np.concatenate([kls[s.id][k] for s in held_nov]) if held_nov else e
        cal[name] = calibrate(e, n)

    def session_scores(s):
        d = display(kls[s.id][0], cal["dynamic"]).mean()
        f = display(kls[s.id][1], cal["safety"]).mean()
        return float(d), float(f), float((d + f) / 2)

    rows = []
    for s in held_s:
        d, f, l = session_scores(s)
        rows.append({"session": s.id, "operator": s.trainee, "expert": s.expert,
                     "rubric": s.score, "dynamic": d, "safety": f, "learned": l})
    labels = [r["expert"] for r in rows]
    validation = {
        "held_out_sessions": len(rows),
        "held_out_experts": int(sum(labels)),
        "auroc": auroc([r["learned"] for r in rows], labels),
        "auroc_dynamic": auroc([r["dynamic"] for r in rows], labels),
        "auroc_safety": auroc([r["safety"] for r in rows], labels),
        "spearman": spearman([r["learned"] for r in rows], [r["rubric"] for r in rows]),
        "held_out_expert_mean_dynamic": float(np.mean([r["dynamic"] for r in rows if r["expert"]])),
        "held_out_expert_mean_safety": float(np.mean([r["safety"] for r in rows if r["expert"]])),
        "novice_median_dynamic": float(np.median([r["dynamic"] for r in rows if not r["expert"]])),
        "novice_median_safety": float(np.median([r["safety"] for r in rows if not r["expert"]])),
    }
    log.info("validation: %s", json.dumps(validation))

    # Expert ranges for the explanations: 5th–95th percentile of the
    # training experts' points after their first window.
    late = np.concatenate([s.resampled["dynamic"][w:] if len(s.resampled["dynamic"]) > w
                           else s.resampled["dynamic"] for s in train_s])
    ranges = [[float(np.percentile(late[:, j], 5)), float(np.percentile(late[:, j], 95))]
              for j in range(late.shape[1])]

    os.makedirs(out, exist_ok=True)
    # The PyTorch weights too, for the eager-mode comparison benchmark.
    torch.save(dyn.state_dict(), os.path.join(out, "dynamics_vae.pt"))
    torch.save(safe.state_dict(), os.path.join(out, "safety_vae.pt"))
    files = {"dynamics_encoder": "dynamics_encoder.onnx", "dynamics_decoder": "dynamics_decoder.onnx",
             "safety_encoder": "safety_encoder.onnx"}
    p = lambda k: os.path.join(out, files[k])
    export_onnx(Encoder(dyn), (xd[:2],), ["window"], ["mu", "logvar"],
                {"window": {0: "batch"}, "mu": {0: "batch"}, "logvar": {0: "batch"}}, p("dynamics_encoder"))
    export_onnx(Encoder(safe), (xs[:2],), ["counts"], ["mu", "logvar"],
                {"counts": {0: "batch"}, "mu": {0: "batch"}, "logvar": {0: "batch"}}, p("safety_encoder"))
    export_onnx(DynamicsDecoder(dyn, w), (mu_d[:2], xd[:2, -1]), ["z", "first"], ["prediction"],
                {"z": {0: "batch"}, "first": {0: "batch"}, "prediction": {0: "batch"}}, p("dynamics_decoder"))

    # Golden vectors: held-out inputs and the PyTorch outputs.
    g = torch.Generator().manual_seed(settings["seed"] + 1)
    vd, _, _ = dynamic_windows(held_s, lo, hi, w, False)
    vs = safety_inputs(held_s, w)
    pick_d = vd[torch.randperm(len(vd), generator=g)[:8]]
    nonzero = vs[vs.sum(1) > 0][:4]
    pick_s = torch.cat([vs[:2], nonzero, torch.tensor([[1.0, 0, 0, 0, 0], [4.0, 2, 3, 1, 2]])])
    with torch.no_grad():
        gd_mu, gd_lv = dyn.encode(pick_d)
        gs_mu, gs_lv = safe.encode(pick_s)
        gpred = dyn.decode(gd_mu, pick_d[:, -1], w)
    worst = 0.0
    for path, feeds, outs in [
        (p("dynamics_encoder"), {"window": pick_d}, [gd_mu, gd_lv]),
        (p("safety_encoder"), {"counts": pick_s}, [gs_mu, gs_lv]),
        (p("dynamics_decoder"), {"z": gd_mu, "first": pick_d[:, -1]}, [gpred]),
    ]:
        for a, b in zip(ort_outputs(path, feeds), outs):
            worst = max(worst, float(np.abs(a - b.numpy()).max()))
    log.info("ONNX Runtime vs PyTorch on the golden vectors: max |diff| %.2e", worst)
    tolist = lambda t: t.numpy().astype(float).tolist()
    golden = {
        "dynamics": {"window": tolist(pick_d), "mu": tolist(gd_mu), "logvar": tolist(gd_lv),
                     "kl": kl_list(gd_mu, gd_lv, ref["dynamic"])},
        "safety": {"counts": tolist(pick_s), "mu": tolist(gs_mu), "logvar": tolist(gs_lv),
                   "kl": kl_list(gs_mu, gs_lv, ref["safety"])},
        "decoder": {"z": tolist(gd_mu), "first": tolist(pick_d[:, -1]), "prediction": tolist(gpred)},
    }
    with open(os.path.join(out, "golden.json"), "w") as f:
        json.dump(golden, f)

    manifest = {
        "format": 1,
        "sample_rate_hz": settings["sample_rate_hz"],
        "window": w,
        "dynamics": {
            "features": data.DYNAMIC_FEATURES,
            "min": lo.tolist(), "max": hi.tolist(),
            "latent": settings["dyn_latent"], "hidden": settings["hidden"],
            "encoder": files["dynamics_encoder"], "decoder": files["dynamics_decoder"],
            "expert": {"mean": ref["dynamic"][0].tolist(), "cov": ref["dynamic"][1].tolist()},
            "calibration": cal["dynamic"],
            "expert_range": ranges,
        },
        "safety": {
            "features": data.SAFETY_FEATURES,
            "latent": settings["safe_latent"],
            "encoder": files["safety_encoder"],
            "expert": {"mean": ref["safety"][0].tolist(), "cov": ref["safety"][1].tolist()},
            "calibration": cal["safety"],
        },
        "training": {
            "data": os.path.basename(csv_path),
            "fingerprint": "sha256:" + fingerprint,
            "sessions": len(sessions),
            "train_operators": train_ops,
            "held_out_experts": held_experts,
            "settings": settings,
            "dynamics": dyn_rec,
            "safety": safe_rec,
            "onnx_vs_pytorch_max_abs": worst,
        },
        "versions": {
            "python": platform.python_version(), "torch": torch.__version__,
            "onnx": onnx.__version__, "onnxruntime": onnxruntime.__version__, "numpy": np.__version__,
        },
        "validation": validation,
    }
    with open(os.path.join(out, "manifest.json"), "w") as f:
        json.dump(manifest, f, indent=1)
    write_report(out, validation, rows, kls, held_s)
    return manifest


def kl_list(mu, lv, ref):
    from .train import kl_to_reference
    return kl_to_reference(mu.double().numpy(), lv.double().numpy(), *ref).tolist()


def write_report(out, validation, rows, kls, held_s):
    with open(os.path.join(out, "evaluation.json"), "w") as f:
        json.dump({"validation": validation, "sessions": rows}, f, indent=1)
    lines = ["# Validation on held-out operators (written by `make models`)", "",
             "| figure | value |", "|---|---|"]
    for k, v in validation.items():
        lines.append(f"| {k} | {v:.3f} |" if isinstance(v, float) else f"| {k} | {v} |")
    lines += ["", "| session | operator | expert | rubric | dynamic | safety | learned |", "|---|---|---|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: -r["learned"]):
        lines.append(f"| {r['session']} | {r['operator']} | {r['expert']} | {r['rubric']:.0f} | "
                     f"{r['dynamic']:.1f} | {r['safety']:.1f} | {r['learned']:.1f} |")
    lines += ["", "Per-step dynamic KL to p_E, experts vs novices: `step_kl.svg`."]
    with open(os.path.join(out, "evaluation.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    expert = np.concatenate([kls[s.id][0] for s in held_s if s.expert])
    novice = np.concatenate([kls[s.id][0] for s in held_s if not s.expert])
    with open(os.path.join(out, "step_kl.svg"), "w") as f:
        f.write(histogram_svg(expert, novice))


def histogram_svg(a, b, bins=40):
    """Two overlaid histograms of log10(KL), as a small SVG."""
    la, lb = np.log10(np.maximum(a, 1e-6)), np.log10(np.maximum(b, 1e-6))
    lo, hi = min(la.min(), lb.min()), max(la.max(), lb.max()) + 1e-9
    edges = np.linspace(lo, hi, bins + 1)
    ha = np.histogram(la, edges)[0] / max(len(la), 1)
    hb = np.histogram(lb, edges)[0] / max(len(lb), 1)
    top = max(ha.max(), hb.max(), 1e-9)
    W, H, bw = 640, 240, 640 / bins
    parts = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H + 40}">',
             f'<text x="8" y="16" font-size="12">per-step dynamic KL to p_E (log10, {lo:.1f} … {hi:.1f}); '
             'blue: held-out experts, red: novices</text>']
    for k in range(bins):
        for h, color in ((ha[k], "#2060c0"), (hb[k], "#c03020")):
            y = H * h / top
            parts.append(f'<rect x="{k * bw:.1f}" y="{H + 20 - y:.1f}" width="{bw - 1:.1f}" '
                         f'height="{y:.1f}" fill="{color}" fill-opacity="0.5"/>')
    parts.append("</svg>")
    return "\n".join(parts) + "\n"
