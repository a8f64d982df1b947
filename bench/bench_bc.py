"""BC training throughput: causalcore.imitation.bc.train_bc against a bare torch loop on the same data.

Prints samples/s for both; the gap is the cost of the graph-conditional input and bookkeeping.
Run: .venv/bin/python bench/bench_bc.py
"""

from __future__ import annotations

import time

import numpy as np
import torch

from causalcore.imitation.bc import BCConfig, train_bc


def bare_loop(x: np.ndarray, y: np.ndarray, steps: int, batch: int, hidden: int) -> float:
    xt, yt = torch.as_tensor(x), torch.as_tensor(y)
    net = torch.nn.Sequential(
        torch.nn.Linear(x.shape[1], hidden), torch.nn.ReLU(),
        torch.nn.Linear(hidden, hidden), torch.nn.ReLU(),
        torch.nn.Linear(hidden, hidden), torch.nn.ReLU(),
        torch.nn.Linear(hidden, 3),
    )
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    g = torch.Generator().manual_seed(0)
    start = time.perf_counter()
    for _ in range(steps):
        idx = torch.randint(0, len(xt), (batch,), generator=g)
        loss = torch.nn.functional.cross_entropy(net(xt[idx]), yt[idx])
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
    return steps * batch / (time.perf_counter() - start)


def main() -> None:
    torch.set_num_threads(1)
    rng = np.random.default_rng(0)
    x = rng.normal(size=(5000, 3)).astype(np.float32)
    y = rng.integers(0, 3, size=5000)
    steps = 3000
    for batch in (64, 256):
        bare = bare_loop(x, y, steps, batch, 64)
        ours = train_bc(x, y, discrete=True, n_actions=3, config=BCConfig(steps=steps, batch_size=batch), seed=0)
        uniform = train_bc(x, y, discrete=True, n_actions=3, config=BCConfig(steps=steps, batch_size=batch, graphs="uniform"), seed=0)
        print(
            f"BC, MountainCar-sized MLP, batch {batch:>3}: bare torch {bare:>10,.0f} samples/s | "
            f"train_bc (all-ones graph) {ours.samples_per_second:>10,.0f} | train_bc (uniform graphs) {uniform.samples_per_second:>10,.0f}"
        )


if __name__ == "__main__":
    main()
