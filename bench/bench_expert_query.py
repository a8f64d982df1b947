"""Algorithm 1's cost: every graph's loss on every expert label, graph-label pairs per second.

Expert query scores all 2^N graphs on the labelled states in one batched pass
(``intervention.per_sample_graph_losses``). Hopper has N = 14: 16,384 graphs,
so 1,000 labels are 16.4M forward rows of the graph-conditional policy (256
units, 4 layers). This times a slice of that on an untrained network of the
same shape (the cost does not depend on the weights) and extrapolates.
Run: .venv/bin/python bench/bench_expert_query.py [--graphs 2048 --labels 250 --threads 1]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from causalcore.imitation.graph_conditional import GraphConditionalMLP
from causalcore.search.graph_losses import per_sample_graph_losses
from causalcore.search.graphs import all_graphs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--graphs", type=int, default=2048, help="graphs timed (of Hopper's 16,384)")
    parser.add_argument("--labels", type=int, default=250)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    rng = np.random.default_rng(0)
    for name, n_vars, n_out, discrete, hidden in (("mountaincar", 3, 3, True, 128), ("hopper", 14, 3, False, 256)):
        model = GraphConditionalMLP(n_vars, n_out, discrete=discrete, hidden=hidden, n_layers=4).eval()
        graphs = all_graphs(n_vars)[: args.graphs]
        states = rng.standard_normal((args.labels, n_vars)).astype(np.float32)
        labels = rng.integers(0, n_out, args.labels) if discrete else rng.standard_normal((args.labels, n_out)).astype(np.float32)
        per_sample_graph_losses(model, states[:8], labels[:8], graphs[:8])  # warm-up
        start = time.perf_counter()
        per_sample_graph_losses(model, states, labels, graphs)
        seconds = time.perf_counter() - start
        rate = len(graphs) * args.labels / seconds
        full = 2**n_vars * 1000 / rate
        print(f"{name:<12} {len(graphs):>6} graphs x {args.labels} labels: {rate:>12,.0f} graph-label pairs/s "
              f"({args.threads} thread); all {2**n_vars:,} graphs x 1,000 labels: {full:.1f} s")


if __name__ == "__main__":
    main()
