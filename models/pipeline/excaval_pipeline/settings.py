"""The settings of a training run: one frozen dataclass, ours by default,
the paper's (Agarwal et al., 2022) one call away."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass


@dataclass(frozen=True)
class TrainSettings:
    """Every setting of a training run. The field names are the command
    line's flags (``beta_dynamics`` is ``--beta-dynamics``) and, in this
    order, the keys of the manifest's ``training.settings``; the types are
    what argparse parses them as."""

    # Seeds the operator splits, the bootstrap intervals, PyTorch (weights, batch order, the
    # reparameterisation noise) and the draw of the golden vectors.
    seed: int = 7
    # The dynamics features (`data.FEATURE_SETS`): "pace_dial", "pace",
    # "paper" or "instant".
    features: str = "pace_dial"
    # What the dynamic score measures (`scoring.DYNAMIC_SCORES`):
    # "prediction_error" (how far the next window is from the expert model's
    # prediction of it; the decoder is trained without its first-point input,
    # so the latent must carry the level) or "kl" (KL of the posterior to the
    # reference, the paper's).
    dynamic_score: str = "kl"
    # 1: the dynamics decoder starts from the window's first point (the
    # paper's); 0: from zeros, so the latent alone must carry where the next
    # window lies (what the prediction error needs, and what keeps the
    # latent informative for the KL score).
    decoder_first_point: int = 0
    # What the safety input counts (`data.SAFETY_COUNTS`): "session" (the
    # counters as Vortex records them, since the session began) or "window"
    # (their rise over the last window).
    safety_counts: str = "session"
    # What the KL is taken against (`calibrate.REFERENCES`): "expert" (p_E,
    # moment-matched to the train split's expert posteriors) or "prior"
    # (N(0, I), as the paper's published code has it).
    reference: str = "expert"
    # The model rate: sessions are brought to it by sample-and-hold.
    sample_rate_hz: float = 1.0
    # Samples per window, of both models' inputs and of the dynamics
    # decoder's prediction.
    window: int = 32
    hidden: int = 32
    dyn_latent: int = 8
    safe_latent: int = 2
    lr: float = 1e-3
    batch: int = 32
    epochs: int = 400
    # Epochs without a better held-out loss before training stops.
    patience: int = 40
    beta_dynamics: float = 0.01
    # Free bits of the dynamics latent (Kingma et al., 2016), nats per
    # dimension: the batch-mean KL of each dimension is not penalised below
    # this, so the latent carries what the decoder can use instead of
    # collapsing to the prior (0: the plain β-weighted KL).
    free_bits_dynamics: float = 0.5
    beta_safety: float = 0.01
    # 1: the held-out loss decodes with teacher forcing; 0: free-running, as
    # the display uses the decoder. An int, not a bool, because the manifest
    # has always recorded it as 0/1 and the flag takes ``1``.
    val_teacher_forcing: int = 0
    # The share of training batches decoded with teacher forcing (the rest
    # free-running).
    teacher_forcing: float = 0.0
    # How the dynamics features are scaled (`data.NORMALISATIONS`):
    # "standard" (by the train split's experts' mean and standard deviation
    # over all their points) or "minmax" (by their minimum and maximum, the
    # paper's configuration and ours until session 17: the engine-off start
    # and the averages' first seconds set the range, so the torque average's
    # running level, 26–31 % for the experts, was 5 % of its scale and the
    # score could not see a heavy load; models/README.md).
    normalisation: str = "standard"
    # Initialisations of the dynamics VAE trained (candidate k's PyTorch
    # streams seeded with ``train.member_seed(seed, k)``; candidate 0's are the
    # single model's), on the same split and data; at most
    # ``train.MAX_MEMBERS``. The ``dynamics_members`` of them with the best
    # dynamic AUROC on the tune split are kept (`select`; models/README.md,
    # "Session 28"): an initialisation can leave the latent's geometry blind
    # to skill, and the tune split, not the test split or a held-out
    # population, is where that shows.
    dynamics_candidates: int = 1
    # Dynamics VAEs in the scorer (an ensemble when more than one): each with
    # its own p_E and display calibration; the dynamic display score is the
    # members' mean. 1: one model.
    dynamics_members: int = 1
    # How the pace (goals per minute since the session began) reads once
    # the course's last goal is met (`data.PACES`): "running" (it keeps
    # falling through the final path to the finish, which meets no goal) or
    # "held" (it holds its value at the last goal). Since session 40, so
    # after the keys the committed manifest has.
    pace: str = "running"
    # A cap on the pace by the dial (`data.PACE_CAPS`): "none", or "dial"
    # (at most the training experts' 95th percentile of pace per % of dial
    # times the session's dial: faster than the fastest experts at its
    # setting reads as that; `data.dial_pace_cap`).
    pace_cap: str = "none"

    def paper(self) -> TrainSettings:
        """The paper's optimiser settings: Adam lr 1e-4, batch 8, 1,000
        epochs and no early stop (patience as long as the run)."""
        return dataclasses.replace(self, lr=1e-4, batch=8, epochs=1000, patience=1000, teacher_forcing=1.0)
