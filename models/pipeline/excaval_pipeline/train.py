"""Training both VAEs on expert sessions, fitting the expert reference
p_E, calibrating the display scores on held-out operators."""

import copy
import logging
import math
import time

import numpy as np
import torch

from . import data
from .nets import DynamicsVAE, SafetyVAE, kl_to_standard

log = logging.getLogger("excaval_pipeline")


def seed_everything(seed: int) -> None:
    torch.manual_seed(seed)
    np.random.seed(seed)
    torch.use_deterministic_algorithms(True)


def prepare(sessions, rate_hz: float) -> None:
    """Resample every session's features to the model rate."""
    for s in sessions:
        s.resampled["dynamic"] = data.resample(s.times, s.dynamic, rate_hz)
        s.resampled["safety"] = data.resample(s.times, s.safety, rate_hz)


def dynamic_windows(sessions, lo, hi, window: int, with_targets: bool):
    """(inputs, firsts, targets) over every window end of every session;
    with targets only where the next ``window`` samples exist."""
    xs, firsts, ys = [], [], []
    for s in sessions:
        pts = data.normalise(s.resampled["dynamic"], lo, hi)
        n = len(pts)
        last = n - window - 1 if with_targets else n - 1
        for e in range(0, last + 1):
            xs.append(data.window_at(pts, e, window))
            firsts.append(pts[e])
            if with_targets:
                ys.append(pts[e + 1: e + 1 + window])
    as_t = lambda a: torch.tensor(np.array(a), dtype=torch.float32)
    return as_t(xs), as_t(firsts), (as_t(ys) if with_targets else None)


def safety_inputs(sessions, window: int):
    xs = []
    for s in sessions:
        c = s.resampled["safety"]
        for e in range(len(c)):
            xs.append(data.safety_at(c, e, window))
    return torch.tensor(np.array(xs), dtype=torch.float32)


def fit(model, loss_fn, train_batches, val_loss_fn, settings, name):
    """Adam with early stopping on the held-out experts' loss; returns the
    best model and the training record."""
    opt = torch.optim.Adam(model.parameters(), lr=settings["lr"])
    best, best_loss, best_epoch, since = copy.deepcopy(model.state_dict()), math.inf, 0, 0
    history = []
    t0 = time.time()
    for epoch in range(1, settings["epochs"] + 1):
        model.train()
        total, count = 0.0, 0
        for batch in train_batches():
            opt.zero_grad()
            loss = loss_fn(model, *batch)
            loss.backward()
            opt.step()
            total += float(loss.detach()) * len(batch[0])
            count += len(batch[0])
        model.eval()
        with torch.no_grad():
            val = float(val_loss_fn(model))
        history.append((epoch, total / max(count, 1), val))
        if val < best_loss - 1e-7:
            best, best_loss, best_epoch, since = copy.deepcopy(model.state_dict()), val, epoch, 0
        else:
            since += 1
        if epoch % 25 == 0 or epoch == 1:
            log.info("%s epoch %d: train %.5f, held-out %.5f (best %.5f at %d)",
                     name, epoch, total / max(count, 1), val, best_loss, best_epoch)
        if since >= settings["patience"]:
            log.info("%s: early stop at epoch %d (best %d)", name, epoch, best_epoch)
            break
    model.load_state_dict(best)
    # Wall time is logged, not recorded: the manifest is reproducible byte
    # for byte.
    log.info("%s: %d epochs in %.1f s", name, len(history), time.time() - t0)
    return model, {
        "best_epoch": best_epoch,
        "epochs_run": len(history),
        "best_held_out_loss": best_loss,
        "first_train_loss": history[0][1] if history else None,
        "best_epoch_train_loss": history[best_epoch - 1][1] if best_epoch else None,
    }


def batches(tensors, batch: int, gen: torch.Generator):
    n = len(tensors[0])

    def it():
        perm = torch.randperm(n, generator=gen)
        for i in range(0, n, batch):
            idx = perm[i: i + batch]
            yield tuple(t[idx] for t in tensors)

    return it


def train_dynamics(train_s, held_s, lo, hi, settings, gen):
    w = settings["window"]
    x, first, y = dynamic_windows(train_s, lo, hi, w, True)
    vx, vfirst, vy = dynamic_windows(held_s, lo, hi, w, True)
    log.info("dynamics: %d training windows, %d held-out", len(x), len(vx))
    model = DynamicsVAE(hidden=settings["hidden"], latent=settings["dyn_latent"])
    beta = settings["beta_dynamics"]

    def loss(m, xb, fb, yb):
        mu, logvar = m.encode(xb)
        z = mu + torch.randn(mu.shape, generator=gen) * (0.5 * logvar).exp()
        # Teacher forcing on a share of the batches, free-running (as
        # evaluated) on the others.
        forced = float(torch.rand(1, generator=gen)) < settings["teacher_forcing"]
        pred = m.decode(z, fb, w, teacher=yb if forced else None)
        return torch.mean((pred - yb) ** 2) + beta * kl_to_standard(mu, logvar).mean()

    def val_loss(m):
        # Held-out loss: z = μ; the decoder teacher-forced (the training
        # objective) or free-running (as the display uses it).
        mu, logvar = m.encode(vx)
        teacher = vy if settings["val_teacher_forcing"] else None
        pred = m.decode(mu, vfirst, w, teacher=teacher)
        return torch.mean((pred - vy) ** 2) + beta * kl_to_standard(mu, logvar).mean()

    return fit(model, loss, batches((x, first, y), settings["batch"], gen), val_loss, settings, "dynamics")


def train_safety(train_s, held_s, settings, gen):
    w = settings["window"]
    x = safety_inputs(train_s, w)
    vx = safety_inputs(held_s, w)
    log.info("safety: %d training steps (%d with an infraction), %d held-out",
             len(x), int((x.sum(1) > 0).sum()), len(vx))
    model = SafetyVAE(latent=settings["safe_latent"])
    beta = settings["beta_safety"]

    def loss(m, xb):
        mu, logvar = m.encode(xb)
        z = mu + torch.randn(mu.shape, generator=gen) * (0.5 * logvar).exp()
        pred = m.decoder(z).squeeze(1)
        return torch.mean((pred - xb.sum(1)) ** 2) + beta * kl_to_standard(mu, logvar).mean()

    def val_loss(m):
        mu, logvar = m.encode(vx)
        pred = m.decoder(mu).squeeze(1)
        return torch.mean((pred - vx.sum(1)) ** 2) + beta * kl_to_standard(mu, logvar).mean()

    return fit(model, loss, batches((x,), settings["batch"], gen), val_loss, settings, "safety")


def expert_reference(mu: np.ndarray, logvar: np.ndarray, ridge: float = 1e-6):
    """p_E: the Gaussian moment-matched to the mixture of the training
    experts' posteriors N(μ_i, diag σ_i²): mean of μ, covariance the mean
    σ² plus the covariance of μ (plus a ridge to keep it invertible)."""
    m = mu.mean(axis=0)
    d = mu - m
    cov = np.diag(np.exp(logvar).mean(axis=0)) + d.T @ d / len(mu)
    cov = cov + ridge * np.eye(len(m))
    return m, cov


def kl_to_reference(mu: np.ndarray, logvar: np.ndarray, m: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """KL(N(μ, diag σ²) ‖ N(m, cov)) per row, closed form (float64)."""
    k = len(m)
    inv = np.linalg.inv(cov)
    _, logdet = np.linalg.slogdet(cov)
    var = np.exp(logvar)
    d = m - mu
    trace = var @ np.diag(inv)
    maha = np.einsum("ij,jk,ik->i", d, inv, d)
    return 0.5 * (trace + maha - k + logdet - logvar.sum(axis=1))
