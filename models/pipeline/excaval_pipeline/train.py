"""The train job: both VAEs on the train split's expert sessions, early
stopping on the tune split's expert sessions."""

from __future__ import annotations

import copy
import logging
import math
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import TypeVar

import numpy as np
import torch
from torch import nn
from torch.utils.data import DataLoader, Sampler, TensorDataset

from . import data
from .data import TrainingData
from .nets import DynamicsVAE, SafetyVAE, free_bits_kl, kl_to_standard
from .settings import TrainSettings

log = logging.getLogger("excaval_pipeline")

Model = TypeVar("Model", bound=nn.Module)
Batch = Sequence[torch.Tensor]


@dataclass(frozen=True)
class FitRecord:
    """How a model's training went, as the manifest records it."""

    best_epoch: int
    epochs_run: int
    best_held_out_loss: float
    first_train_loss: float | None
    best_epoch_train_loss: float | None


@dataclass(frozen=True)
class Member:
    """A further member of the dynamics ensemble: its model, how its
    training went and the seed of its PyTorch streams."""

    model: DynamicsVAE
    record: FitRecord
    seed: int


@dataclass(frozen=True)
class TrainedModels:
    """The train job's output: both models, in eval mode, with the best
    held-out epoch's weights; ``dynamics`` is the dynamics ensemble's first
    member (the only one with ``dynamics_members`` 1), ``ensemble`` the
    others, in order. Before `select`, every candidate: ``dynamics`` the one
    of ``settings.seed``, ``ensemble`` the others in seed order."""

    dynamics: DynamicsVAE
    safety: SafetyVAE
    dynamics_record: FitRecord
    safety_record: FitRecord
    ensemble: tuple[Member, ...] = ()

    def dynamics_models(self) -> list[DynamicsVAE]:
        """Every member of the dynamics ensemble, the first first."""
        return [self.dynamics, *(m.model for m in self.ensemble)]


def seed_everything(seed: int) -> None:
    torch.manual_seed(seed)
    # Nothing draws from NumPy's global RNG (the operator split has a
    # Generator of its own); seeded all the same, so that nothing ever can
    # unseeded.
    np.random.seed(seed)  # noqa: NPY002
    torch.use_deterministic_algorithms(True)


class EpochPermutation(Sampler[int]):
    """The indices 0…n−1 in the order of one ``torch.randperm(n, generator)``,
    drawn anew at the start of each pass.

    Not ``RandomSampler(generator=...)``: it draws the same permutation
    first but, when its iterator runs out, one more (unused) one. The
    generator is shared with the training noise, so that extra draw would
    shift every later random number and change the trained models. This
    sampler draws exactly once per epoch, when the first batch is asked
    for, as the hand-made batcher it replaced did (checked against torch 2.15)."""

    def __init__(self, n: int, generator: torch.Generator):
        self.n = n
        self.generator = generator

    def __len__(self) -> int:
        return self.n

    def __iter__(self) -> Iterator[int]:
        order: list[int] = torch.randperm(self.n, generator=self.generator).tolist()
        yield from order


def epoch_batches(
    tensors: Sequence[torch.Tensor], batch: int, gen: torch.Generator
) -> DataLoader[tuple[torch.Tensor, ...]]:
    """Shuffled batches of rows of ``tensors``, a fresh order each pass,
    drawn from ``gen``."""
    dataset = TensorDataset(*tensors)
    return DataLoader(
        dataset,
        batch_size=batch,
        sampler=EpochPermutation(len(dataset), gen),
        # Each pass draws a worker base seed from this generator (from the
        # global RNG when there is none, which would shift the next model's
        # initial weights). No workers run, so its values are never used:
        # a generator of its own keeps both ``gen`` and the global RNG
        # untouched.
        generator=torch.Generator().manual_seed(0),
    )


def fit(
    model: Model,
    batch_loss: Callable[[Model, Batch], torch.Tensor],
    batches: DataLoader[tuple[torch.Tensor, ...]],
    held_out_loss: Callable[[Model], torch.Tensor],
    settings: TrainSettings,
    name: str,
) -> tuple[Model, FitRecord]:
    """Adam with early stopping on the tune experts' loss; returns the
    model with the best epoch's weights and the training record."""
    opt = torch.optim.Adam(model.parameters(), lr=settings.lr)
    best, best_loss, best_epoch, since = copy.deepcopy(model.state_dict()), math.inf, 0, 0
    history = []
    t0 = time.time()
    for epoch in range(1, settings.epochs + 1):
        model.train()
        total, count = 0.0, 0
        for batch in batches:
            opt.zero_grad()
            loss = batch_loss(model, batch)
            loss.backward()  # type: ignore[no-untyped-call]  # torch leaves Tensor.backward unannotated
            opt.step()
            total += float(loss.detach()) * len(batch[0])
            count += len(batch[0])
        model.eval()
        with torch.no_grad():
            val = float(held_out_loss(model))
        history.append((epoch, total / max(count, 1), val))
        if val < best_loss - 1e-7:
            best, best_loss, best_epoch, since = copy.deepcopy(model.state_dict()), val, epoch, 0
        else:
            since += 1
        if epoch % 25 == 0 or epoch == 1:
            log.info(
                "%s epoch %d: train %.5f, held-out %.5f (best %.5f at %d)",
                name,
                epoch,
                total / max(count, 1),
                val,
                best_loss,
                best_epoch,
            )
        if since >= settings.patience:
            log.info("%s: early stop at epoch %d (best %d)", name, epoch, best_epoch)
            break
    model.load_state_dict(best)
    # Wall time is logged, not recorded: the manifest is reproducible byte
    # for byte.
    log.info("%s: %d epochs in %.1f s", name, len(history), time.time() - t0)
    return model, FitRecord(
        best_epoch=best_epoch,
        epochs_run=len(history),
        best_held_out_loss=best_loss,
        first_train_loss=history[0][1] if history else None,
        best_epoch_train_loss=history[best_epoch - 1][1] if best_epoch else None,
    )


def train_dynamics(
    train_s: Sequence[data.ResampledSession],
    held_s: Sequence[data.ResampledSession],
    lo: data.FloatArray,
    hi: data.FloatArray,
    settings: TrainSettings,
    gen: torch.Generator,
) -> tuple[DynamicsVAE, FitRecord]:
    w = settings.window
    x, first, y = data.dynamic_training_windows(train_s, lo, hi, w)
    vx, vfirst, vy = data.dynamic_training_windows(held_s, lo, hi, w)
    if not settings.decoder_first_point:
        # No first-point input: the latent alone must carry where the next
        # window lies, so a window unlike the experts' is predicted badly
        # and the posterior tells windows apart.
        first, vfirst = torch.zeros_like(first), torch.zeros_like(vfirst)
    log.info("dynamics: %d training windows, %d held-out", len(x), len(vx))
    model = DynamicsVAE(features=len(lo), hidden=settings.hidden, latent=settings.dyn_latent)
    beta = settings.beta_dynamics

    def loss(m: DynamicsVAE, batch: Batch) -> torch.Tensor:
        xb, fb, yb = batch
        mu, logvar = m.encode(xb)
        z = mu + torch.randn(mu.shape, generator=gen) * (0.5 * logvar).exp()
        # Teacher forcing on a share of the batches, free-running (as
        # evaluated) on the others.
        forced = float(torch.rand(1, generator=gen)) < settings.teacher_forcing
        pred = m.decode(z, fb, w, teacher=yb if forced else None)
        return torch.mean((pred - yb) ** 2) + beta * free_bits_kl(mu, logvar, settings.free_bits_dynamics)

    def val_loss(m: DynamicsVAE) -> torch.Tensor:
        # Held-out loss: z = μ; the decoder teacher-forced (the training
        # objective) or free-running (as the display uses it).
        mu, logvar = m.encode(vx)
        teacher = vy if settings.val_teacher_forcing else None
        pred = m.decode(mu, vfirst, w, teacher=teacher)
        return torch.mean((pred - vy) ** 2) + beta * free_bits_kl(mu, logvar, settings.free_bits_dynamics)

    return fit(model, loss, epoch_batches((x, first, y), settings.batch, gen), val_loss, settings, "dynamics")


def train_safety(
    train_s: Sequence[data.ResampledSession],
    held_s: Sequence[data.ResampledSession],
    settings: TrainSettings,
    gen: torch.Generator,
) -> tuple[SafetyVAE, FitRecord]:
    w = settings.window
    x = data.safety_inputs(train_s, w, settings.safety_counts)
    vx = data.safety_inputs(held_s, w, settings.safety_counts)
    log.info(
        "safety: %d training steps (%d with an infraction), %d held-out", len(x), int((x.sum(1) > 0).sum()), len(vx)
    )
    model = SafetyVAE(latent=settings.safe_latent)
    beta = settings.beta_safety

    def loss(m: SafetyVAE, batch: Batch) -> torch.Tensor:
        (xb,) = batch
        mu, logvar = m.encode(xb)
        z = mu + torch.randn(mu.shape, generator=gen) * (0.5 * logvar).exp()
        pred = m.decoder(z).squeeze(1)
        return torch.mean((pred - xb.sum(1)) ** 2) + beta * kl_to_standard(mu, logvar).mean()

    def val_loss(m: SafetyVAE) -> torch.Tensor:
        mu, logvar = m.encode(vx)
        pred = m.decoder(mu).squeeze(1)
        return torch.mean((pred - vx.sum(1)) ** 2) + beta * kl_to_standard(mu, logvar).mean()

    return fit(model, loss, epoch_batches((x,), settings.batch, gen), val_loss, settings, "safety")


SAFETY_SEED_OFFSET = 1_000
"""The safety VAE's streams are seeded from ``settings.seed`` plus this, so
that nothing the dynamics VAE does (its length of training, its settings)
moves the safety VAE. Until session 18 both drew from one generator and
the global RNG in turn, so a dynamics change that stopped its training at
another epoch retrained the safety VAE too."""


MEMBER_SEED_STRIDE = 100
"""Member k of the dynamics ensemble seeds its streams with ``settings.seed
+ k · MEMBER_SEED_STRIDE`` (`member_seed`)."""

MAX_MEMBERS = SAFETY_SEED_OFFSET // MEMBER_SEED_STRIDE - 1
"""So that no member's seed reaches the safety VAE's."""


def member_seed(seed: int, k: int) -> int:
    """The seed of the dynamics ensemble's member k (0: ``seed`` itself, so
    a single model is what it was before the ensemble)."""
    return seed + k * MEMBER_SEED_STRIDE


def train(training: TrainingData, settings: TrainSettings) -> TrainedModels:
    """The train job: seeded from ``settings.seed`` alone, so two runs on the
    same data give the same weights. The dynamics VAE's initial weights
    come from the global RNG seeded with ``settings.seed`` and its batches
    and noise from a generator of the same seed; the safety VAE's from both
    reseeded with ``settings.seed + SAFETY_SEED_OFFSET``, so each model
    depends on its own settings and the data alone; each further member of
    the dynamics ensemble from both reseeded with its `member_seed`, so a
    member is the model a single-model run with that seed (and this split)
    trains, and adding members moves none of the others."""
    k, m = settings.dynamics_candidates, settings.dynamics_members
    if not 1 <= m <= k <= MAX_MEMBERS:
        raise SystemExit(
            f"dynamics_members {m} and dynamics_candidates {k} need 1 <= members <= candidates <= {MAX_MEMBERS}"
        )
    seed_everything(settings.seed)
    gen = torch.Generator().manual_seed(settings.seed)
    lo, hi = training.feature_min, training.feature_max
    tune_experts = [s for s in training.tune_sessions if s.expert]
    dyn, dyn_rec = train_dynamics(training.train_sessions, tune_experts, lo, hi, settings, gen)
    safety_seed = settings.seed + SAFETY_SEED_OFFSET
    torch.manual_seed(safety_seed)
    safety_gen = torch.Generator().manual_seed(safety_seed)
    safe, safe_rec = train_safety(training.train_sessions, tune_experts, settings, safety_gen)
    ensemble = []
    # Every candidate (`select` keeps the members among them).
    for k in range(1, settings.dynamics_candidates):
        seed = member_seed(settings.seed, k)
        seed_everything(seed)
        model, rec = train_dynamics(
            training.train_sessions, tune_experts, lo, hi, settings, torch.Generator().manual_seed(seed)
        )
        model.eval()
        ensemble.append(Member(model, rec, seed))
    dyn.eval()
    safe.eval()
    return TrainedModels(dyn, safe, dyn_rec, safe_rec, tuple(ensemble))
