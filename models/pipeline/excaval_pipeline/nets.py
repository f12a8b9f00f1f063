"""The two VAEs, as the paper has them (Agarwal et al., section 3)."""

from __future__ import annotations

import torch
from torch import nn


class DynamicsVAE(nn.Module):
    """LSTM encoder of a (window × 3) series → μ, log σ² of a latent;
    an LSTM decoder whose hidden and cell states start from z through a
    linear layer predicts the next ``window`` samples, fed the previous
    true sample while training (teacher forcing) and its own output when
    evaluating."""

    def __init__(self, features: int = 3, hidden: int = 32, latent: int = 8):
        super().__init__()
        self.hidden = hidden
        self.encoder = nn.LSTM(features, hidden, batch_first=True)
        self.mu = nn.Sequential(nn.Linear(hidden, hidden), nn.ELU(), nn.Linear(hidden, latent))
        self.logvar = nn.Sequential(nn.Linear(hidden, hidden), nn.ELU(), nn.Linear(hidden, latent))
        self.init_state = nn.Linear(latent, 2 * hidden)
        self.decoder = nn.LSTM(features, hidden, batch_first=True)
        self.out = nn.Linear(hidden, features)

    def encode(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        _, (h, _) = self.encoder(x)
        h = h[-1]
        return self.mu(h), self.logvar(h)

    def decode(
        self, z: torch.Tensor, first: torch.Tensor, steps: int, teacher: torch.Tensor | None = None
    ) -> torch.Tensor:
        """Predict ``steps`` samples after ``first`` (batch × features).
        With ``teacher`` (batch × steps × features, the true samples),
        step k is fed the true sample k−1; without, its own prediction."""
        hc = torch.tanh(self.init_state(z))
        h0 = hc[:, : self.hidden].unsqueeze(0).contiguous()
        c0 = hc[:, self.hidden :].unsqueeze(0).contiguous()
        if teacher is not None:
            inputs = torch.cat([first.unsqueeze(1), teacher[:, :-1]], dim=1)
            y, _ = self.decoder(inputs, (h0, c0))
            forced: torch.Tensor = self.out(y)
            return forced
        outs = []
        prev, state = first.unsqueeze(1), (h0, c0)
        for _ in range(steps):
            y, state = self.decoder(prev, state)
            prev = self.out(y)
            outs.append(prev)
        return torch.cat(outs, dim=1)


class SafetyVAE(nn.Module):
    """Two layers of 8 units over the 5 infraction features → μ, log σ² of
    a 2-d latent; a decoder predicts the total infractions from z (no
    reconstruction of the input)."""

    def __init__(self, features: int = 5, width: int = 8, latent: int = 2):
        super().__init__()
        self.body = nn.Sequential(nn.Linear(features, width), nn.ELU(), nn.Linear(width, width), nn.ELU())
        self.mu = nn.Linear(width, latent)
        self.logvar = nn.Linear(width, latent)
        self.decoder = nn.Sequential(nn.Linear(latent, width), nn.ELU(), nn.Linear(width, 1))

    def encode(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        h = self.body(x)
        return self.mu(h), self.logvar(h)


class Encoder(nn.Module):
    """Export wrapper: input → (mu, logvar)."""

    def __init__(self, vae: DynamicsVAE | SafetyVAE):
        super().__init__()
        self.vae = vae

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.vae.encode(x)


class DynamicsDecoder(nn.Module):
    """Export wrapper: (z, first sample) → the predicted next window,
    free-running (what the predicted-versus-actual display draws)."""

    def __init__(self, vae: DynamicsVAE, steps: int):
        super().__init__()
        self.vae = vae
        self.steps = steps

    def forward(self, z: torch.Tensor, first: torch.Tensor) -> torch.Tensor:
        return self.vae.decode(z, first, self.steps)


def kl_to_standard(mu: torch.Tensor, logvar: torch.Tensor) -> torch.Tensor:
    """KL(N(mu, diag e^logvar) ‖ N(0, I)) per row."""
    return 0.5 * torch.sum(mu.pow(2) + logvar.exp() - 1.0 - logvar, dim=1)


def kl_per_dimension(mu: torch.Tensor, logvar: torch.Tensor) -> torch.Tensor:
    """KL(N(mu, diag e^logvar) ‖ N(0, I)) of each latent dimension, per row."""
    return 0.5 * (mu.pow(2) + logvar.exp() - 1.0 - logvar)


def free_bits_kl(mu: torch.Tensor, logvar: torch.Tensor, free_bits: float) -> torch.Tensor:
    """The batch's KL term with free bits: each dimension's batch-mean KL,
    floored at ``free_bits`` nats, summed over dimensions; with 0 the plain
    batch mean of ``kl_to_standard``."""
    if free_bits <= 0.0:
        return kl_to_standard(mu, logvar).mean()
    return torch.clamp(kl_per_dimension(mu, logvar).mean(dim=0), min=free_bits).sum()
