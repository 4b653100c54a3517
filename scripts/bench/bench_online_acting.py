"""Greedy action of equi_unet as online training calls it: eval mode for the action, train mode after.

Before the filter cache survived train/eval switches, every switch dropped the 15 expanded filters of
each primitive, and each action expanded them again. Prints ms per action both ways (the old way is
simulated by dropping the caches), after 5 untimed calls, 40 timed, twice each.

    python scripts/bench/bench_online_acting.py [--threads 2]
"""

from __future__ import annotations

import argparse
import time

import torch

from pixelds.learning.networks import build_network, network_config
from pixelds.learning.networks.equi_unet import SteerableConv


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--threads", type=int, default=2)
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    net = build_network(network_config(arch="equi_unet"))
    depth, in_hand, holding = (
        torch.rand(1, 90, 90) * 0.05,
        torch.zeros(1, 24, 24),
        torch.zeros(1, dtype=torch.long),
    )
    convs = [m for m in net.modules() if isinstance(m, SteerableConv)]

    def act(drop: bool) -> None:
        net.eval()
        if drop:
            for m in convs:
                m.clear_cache()
        with torch.no_grad():
            net.q_all(depth, in_hand, holding)
        net.train()

    for drop in (True, False, True, False):
        for _ in range(5):
            act(drop)
        t = time.perf_counter()
        for _ in range(40):
            act(drop)
        label = "filters dropped at each switch (before)" if drop else "filters kept (now)"
        print(f"{label}: {(time.perf_counter() - t) / 40 * 1000:.1f} ms per action")


if __name__ == "__main__":
    main()
