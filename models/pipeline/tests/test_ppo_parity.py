"""The Rust PPO (``src/ppo/``) equals PyTorch on the golden vectors that
``tests/it/ppo_parity.rs`` writes to ``tests/data/ppo_golden.json``
(issue #11 §2).

The file holds a network in ``nn.Linear``'s layout, a minibatch, the loss
coefficients, the loss parts and gradient the hand-derived Rust code
computes, and the network after each of three optimiser steps taken as
``src/ppo/train.rs`` takes them. Here the same network is rebuilt in
float64, the loss is CleanRL's ``ppo_continuous_action`` written with torch
ops, the gradient comes from autograd and the steps from
``clip_grad_norm_`` and two ``torch.optim.Adam``. The Rust test fails when
the file is stale, so the two sides are compared on what the code computes.

Tolerances are absolute: 1e-9 on the loss parts and the gradient norm, 1e-6
on every gradient and parameter element (no element here exceeds 1 in
magnitude, so absolute is the stricter choice).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
import torch
from torch import nn
from torch.distributions import Normal

PIPELINE = Path(__file__).resolve().parents[1]
GOLDEN = PIPELINE.parents[1] / "tests" / "data" / "ppo_golden.json"
REGENERATE = "EXCAVAL_BLESS=1 cargo test --test it ppo_parity"

LOSS_TOL = 1e-9
GRAD_TOL = 1e-6
PARAM_TOL = 1e-6

Golden = dict[str, Any]


@pytest.fixture(scope="module")
def golden() -> Golden:
    assert GOLDEN.exists(), f"{GOLDEN} is missing: write it with `{REGENERATE}`"
    data: Golden = json.loads(GOLDEN.read_text())
    return data


def f64(x: Any) -> torch.Tensor:
    return torch.tensor(x, dtype=torch.float64)


def mlp(layers: list[dict[str, Any]]) -> nn.Sequential:
    """``nn.Linear`` layers with the file's weights, ``nn.ELU`` between them."""
    mods: list[nn.Module] = []
    for k, layer in enumerate(layers):
        w, b = f64(layer["w"]), f64(layer["b"])
        lin = nn.Linear(w.shape[1], w.shape[0], dtype=torch.float64)
        with torch.no_grad():
            lin.weight.copy_(w)
            lin.bias.copy_(b)
        mods.append(lin)
        if k + 1 < len(layers):
            mods.append(nn.ELU())
    return nn.Sequential(*mods)


class ActorCritic:
    """The Rust ``ActorCritic`` in torch: actor, state-independent log σ, critic."""

    def __init__(self, net: Golden) -> None:
        self.actor = mlp(net["actor"])
        self.log_std = nn.Parameter(f64(net["log_std"]))
        self.critic = mlp(net["critic"])

    def actor_params(self) -> list[nn.Parameter]:
        return [*self.actor.parameters(), self.log_std]

    def critic_params(self) -> list[nn.Parameter]:
        return list(self.critic.parameters())

    def named(self) -> dict[str, torch.Tensor]:
        """Every parameter under the name :func:`tensors` gives it."""
        out: dict[str, torch.Tensor] = {}
        for part, seq in (("actor", self.actor), ("critic", self.critic)):
            linears = [m for m in seq if isinstance(m, nn.Linear)]
            for k, lin in enumerate(linears):
                out[f"{part}[{k}].w"] = lin.weight
                out[f"{part}[{k}].b"] = lin.bias
        out["log_std"] = self.log_std
        return out


def tensors(net: Golden) -> dict[str, torch.Tensor]:
    """A network (or gradient) of the file, tensor by tensor."""
    out = {"log_std": f64(net["log_std"])}
    for part in ("actor", "critic"):
        for k, layer in enumerate(net[part]):
            out[f"{part}[{k}].w"] = f64(layer["w"])
            out[f"{part}[{k}].b"] = f64(layer["b"])
    return out


def ppo_loss(ac: ActorCritic, mb: Golden, coefs: Golden) -> tuple[torch.Tensor, dict[str, float]]:
    """CleanRL ``ppo_continuous_action``'s loss on one minibatch, and its diagnostics."""
    obs, actions = f64(mb["obs"]), f64(mb["actions"])
    logp, adv, returns, values = (f64(mb[k]) for k in ("logp", "adv", "returns", "values"))
    clip = coefs["clip"]
    mean = ac.actor(obs)
    std = torch.exp(ac.log_std.expand_as(mean))
    dist = Normal(mean, std)
    # torch leaves Normal.log_prob and Normal.entropy unannotated.
    newlogprob = dist.log_prob(actions).sum(1)  # type: ignore[no-untyped-call]
    entropy = dist.entropy().sum(1)  # type: ignore[no-untyped-call]
    newvalue = ac.critic(obs).view(-1)

    logratio = newlogprob - logp
    ratio = logratio.exp()
    with torch.no_grad():
        approx_kl = ((ratio - 1) - logratio).mean()
        clip_frac = ((ratio - 1.0).abs() > clip).to(torch.float64).mean()
    if coefs["norm_adv"]:
        adv = (adv - adv.mean()) / (adv.std() + 1e-8)
    pg_loss1 = -adv * ratio
    pg_loss2 = -adv * torch.clamp(ratio, 1 - clip, 1 + clip)
    pg_loss = torch.max(pg_loss1, pg_loss2).mean()
    if coefs["clip_value"]:
        v_loss_unclipped = (newvalue - returns) ** 2
        v_clipped = values + torch.clamp(newvalue - values, -clip, clip)
        v_loss_clipped = (v_clipped - returns) ** 2
        v_loss = 0.5 * torch.max(v_loss_unclipped, v_loss_clipped).mean()
    else:
        v_loss = 0.5 * ((newvalue - returns) ** 2).mean()
    entropy_loss = entropy.mean()
    loss = pg_loss - coefs["ent_coef"] * entropy_loss + v_loss * coefs["vf_coef"]
    parts = {
        "loss": loss.item(),
        "policy": pg_loss.item(),
        "value": v_loss.item(),
        "entropy": entropy_loss.item(),
        "approx_kl": approx_kl.item(),
        "clip_frac": clip_frac.item(),
    }
    return loss, parts


def assert_parts(rust: Golden, torch_parts: dict[str, float], where: str) -> float:
    """Every loss part within ``LOSS_TOL``; returns the largest difference."""
    assert set(rust) == set(torch_parts), where
    worst = 0.0
    for k, v in torch_parts.items():
        d = abs(v - rust[k])
        assert d <= LOSS_TOL, f"{where} {k}: torch {v!r}, rust {rust[k]!r} (|Δ| = {d:.3e})"
        worst = max(worst, d)
    return worst


def assert_close(name: str, torch_value: torch.Tensor, rust: torch.Tensor, tol: float) -> float:
    """Same shape and every element within ``tol``; returns the largest difference."""
    assert torch_value.shape == rust.shape, f"{name}: torch {tuple(torch_value.shape)}, rust {tuple(rust.shape)}"
    d = (torch_value.detach() - rust).abs().max().item()
    assert d <= tol, f"{name}: max |torch − rust| = {d:.3e} > {tol:.0e}"
    return d


def loss_and_gradient_differences(golden: Golden) -> tuple[float, float]:
    """Largest differences of the loss parts and of the gradient at the file's network."""
    ac = ActorCritic(golden["net"])
    loss, parts = ppo_loss(ac, golden["minibatch"], golden["coefs"])
    assert 0.0 < parts["clip_frac"] < 1.0, "the case should clip some ratios and not all"
    loss.backward()  # type: ignore[no-untyped-call]  # torch leaves Tensor.backward unannotated
    worst_loss = assert_parts(golden["loss"], parts, "loss")
    worst_grad = 0.0
    rust = tensors(golden["grad"])
    named = ac.named()
    assert set(named) == set(rust)
    for name, p in named.items():
        assert p.grad is not None, name
        worst_grad = max(worst_grad, assert_close(f"grad {name}", p.grad, rust[name], GRAD_TOL))
    return worst_loss, worst_grad


def step_differences(golden: Golden) -> tuple[float, float]:
    """Largest differences of the loss parts and gradient norms, and of the
    parameters, over the three steps."""
    ac = ActorCritic(golden["net"])
    opt = golden["optimiser"]
    betas = (opt["betas"][0], opt["betas"][1])
    adam_actor = torch.optim.Adam(ac.actor_params(), lr=opt["lr_actor"], betas=betas, eps=opt["eps"])
    adam_critic = torch.optim.Adam(ac.critic_params(), lr=opt["lr_critic"], betas=betas, eps=opt["eps"])
    worst_loss = worst_param = 0.0
    assert len(golden["steps"]) == 3
    for k, step in enumerate(golden["steps"]):
        adam_actor.zero_grad()
        adam_critic.zero_grad()
        loss, parts = ppo_loss(ac, golden["minibatch"], golden["coefs"])
        loss.backward()  # type: ignore[no-untyped-call]
        norm = nn.utils.clip_grad_norm_(ac.actor_params() + ac.critic_params(), opt["max_grad_norm"])
        adam_actor.step()
        adam_critic.step()
        worst_loss = max(worst_loss, assert_parts(step["loss"], parts, f"step {k + 1} loss"))
        d = abs(norm.item() - step["grad_norm"])
        assert d <= LOSS_TOL, f"step {k + 1} gradient norm: torch {norm.item()!r}, rust {step['grad_norm']!r}"
        worst_loss = max(worst_loss, d)
        rust = tensors(step["net"])
        for name, p in ac.named().items():
            worst_param = max(worst_param, assert_close(f"step {k + 1} {name}", p, rust[name], PARAM_TOL))
    return worst_loss, worst_param


def test_the_rust_loss_and_gradient_equal_pytorch_autograd(golden: Golden) -> None:
    loss_and_gradient_differences(golden)


def test_three_rust_steps_equal_clip_grad_norm_and_torch_adam(golden: Golden) -> None:
    step_differences(golden)
