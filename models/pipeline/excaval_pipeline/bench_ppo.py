"""PyTorch eager timing of the work the Rust PPO does per call
(``benches/ppo.rs`` runs this between its own rounds): the actor-critic's
forward pass on 8 observations, and one minibatch update of 64 (CleanRL's
loss, backward, ``clip_grad_norm_``, two Adam steps), float64 as the Rust
side, one thread. Prints one JSON object: seconds per call for each."""

import json
import sys
import time

import torch
from torch import nn
from torch.distributions import Normal


def mlp(inputs: int, outputs: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(inputs, 64), nn.ELU(), nn.Linear(64, 64), nn.ELU(), nn.Linear(64, outputs))


def main() -> None:
    calls = int(sys.argv[1]) if len(sys.argv) > 1 else 2000
    torch.set_num_threads(1)
    torch.manual_seed(3)
    dtype = torch.float64
    actor, critic = mlp(19, 4).to(dtype), mlp(19, 1).to(dtype)
    log_std = nn.Parameter(torch.zeros(4, dtype=dtype))
    opt_a = torch.optim.Adam([*actor.parameters(), log_std], lr=3e-4, eps=1e-5)
    opt_c = torch.optim.Adam(critic.parameters(), lr=1e-3, eps=1e-5)
    obs8 = torch.rand(8, 19, dtype=dtype) * 2 - 1
    obs = torch.rand(64, 19, dtype=dtype) * 2 - 1
    with torch.no_grad():
        dist = Normal(actor(obs), log_std.exp())
        actions = dist.sample()  # type: ignore[no-untyped-call]
        old_logp = dist.log_prob(actions).sum(1) - 0.05  # type: ignore[no-untyped-call]
        old_v = critic(obs).squeeze(1)
    adv = (torch.arange(64, dtype=dtype) * 7 % 5) - 2
    returns = old_v + 0.5

    def act() -> None:
        with torch.no_grad():
            mean = actor(obs8)
            d = Normal(mean, log_std.exp())
            a = d.sample()  # type: ignore[no-untyped-call]
            d.log_prob(a).sum(1)  # type: ignore[no-untyped-call]
            critic(obs8)

    def update() -> None:
        d = Normal(actor(obs), log_std.exp())
        logp = d.log_prob(actions).sum(1)  # type: ignore[no-untyped-call]
        ratio = (logp - old_logp).exp()
        a = (adv - adv.mean()) / (adv.std() + 1e-8)
        pg = torch.max(-a * ratio, -a * torch.clamp(ratio, 0.8, 1.2)).mean()
        v = critic(obs).squeeze(1)
        v_clipped = old_v + torch.clamp(v - old_v, -0.2, 0.2)
        v_loss = 0.5 * torch.max((v - returns) ** 2, (v_clipped - returns) ** 2).mean()
        loss = pg + 0.5 * v_loss
        opt_a.zero_grad()
        opt_c.zero_grad()
        loss.backward()
        nn.utils.clip_grad_norm_([*actor.parameters(), log_std, *critic.parameters()], 0.5)
        opt_a.step()
        opt_c.step()

    out = {}
    for name, f in (("act", act), ("update", update)):
        f()  # warm up
        t0 = time.perf_counter()
        for _ in range(calls):
            f()
        out[name] = (time.perf_counter() - t0) / calls
    print(json.dumps(out))


if __name__ == "__main__":
    main()
