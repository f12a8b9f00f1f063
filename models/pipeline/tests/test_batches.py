"""The training batches come from a ``DataLoader`` in exactly the order,
and with exactly the random draws, of the hand-made batcher it replaced:
the committed models depend on both."""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence

import torch

from excaval_pipeline.train import epoch_batches


def old_batches(
    tensors: Sequence[torch.Tensor], batch: int, gen: torch.Generator
) -> Iterator[tuple[torch.Tensor, ...]]:
    """One epoch of the batcher ``train.py`` had before, verbatim."""
    n = len(tensors[0])
    perm = torch.randperm(n, generator=gen)
    for i in range(0, n, batch):
        idx = perm[i : i + batch]
        yield tuple(t[idx] for t in tensors)


def one_epoch(batches: Iterable[Sequence[torch.Tensor]], gen: torch.Generator) -> list[torch.Tensor]:
    """The batches' tensors, each followed by the noise training would draw
    from the same generator before the next batch."""
    seen: list[torch.Tensor] = []
    for b in batches:
        seen.extend(b)
        seen.append(torch.randn(3, generator=gen))
    return seen


def test_the_loader_gives_the_old_batches_and_draws_as_the_old_batcher() -> None:
    x = torch.arange(70 * 3, dtype=torch.float32).reshape(70, 3)
    y = torch.arange(70, dtype=torch.float32) * -1.0
    old_gen, new_gen = torch.Generator().manual_seed(3), torch.Generator().manual_seed(3)
    torch.manual_seed(11)
    global_before = torch.get_rng_state()
    loader = epoch_batches((x, y), 32, new_gen)
    for _ in range(3):  # a fresh permutation each epoch
        old = one_epoch(old_batches((x, y), 32, old_gen), old_gen)
        new = one_epoch(loader, new_gen)
        assert len(old) == len(new) == 3 * 3
        for a, b in zip(old, new, strict=True):
            assert torch.equal(a, b)
    assert torch.equal(old_gen.get_state(), new_gen.get_state())
    # The next model's initial weights come from the global RNG: untouched.
    assert torch.equal(torch.get_rng_state(), global_before)
