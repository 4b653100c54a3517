"""Benchmark the Q-map architectures: parameters, greedy action time, training-update time.

Per architecture: parameter count; time of one greedy action selection (one state, all R x H x W
actions, place network, eval mode, no grad); time of one training update (forward + backward + Adam
step) at each batch size, once with a loss over all actions (softmax cross-entropy over the whole map
against an expert action, as in DAgger/ADET) and once with a loss over given actions (Huber on q_at,
as in DQN/Q*). Batches are half pick, half place. Then, for the proposed FCN (d), the batched rotation
path against a Python loop over rotations, timed alternately so that load drifts hit both alike.

    python scripts/bench/bench_networks.py --device cpu --repeats 3
    python scripts/bench/bench_networks.py --device cuda --repeats 10 --amp

The "GFLOP/s" column is the first batch size's cross-entropy update: its floating-point operations
(forward and backward, counted by torch's FLOP counter) over its time, and that rate as a share of a
plain ``conv2d``'s forward and backward (64 channels, 3x3, a 16 x 96 x 96 batch) timed the same way on
the same CPU: the machine's practical limit, so a regression in the hot path shows as a lower share.

Greedy cells are steady state (``--greedy-warmup`` untimed calls first): an agent selects thousands of
actions, and networks (c)/(d) pack their big kernel-decoder weight once the same weights come twice
(pixelds/learning/networks/packed_linear.py). Cells are the best of ``--repeats`` runs by default
(``--stat median`` for the median): on a shared machine the minimum is the stable estimate of the
uncontended time. The "others %" column is the share of all CPUs used by *other* processes while a row
was measured (from /proc/stat); on a shared 2-core machine anything above a few percent makes CPU
timings noisy, because torch's worker threads then wait for each other.

Allocator note (CPU): PyTorch's CPU allocator does not cache, and glibc hands every freed block above
32 MB back to the OS, so each training step page-faults its big activations in afresh. In this VM that
was 17 GB of page faults per batch-16 update of FCN (d), and it made the batched rotation path look 2x
slower than the loop. The PyTorch CPU tuning guide's cure is jemalloc/tcmalloc; without them, this
script re-executes itself with glibc's MALLOC_MMAP_MAX_=0 / MALLOC_TRIM_THRESHOLD_ (keep freed memory)
unless --no-malloc-tuning is given. Training runs on CPU benefit from the same setting.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable

import torch
import torch.nn.functional as F

from pixelds.learning.networks import (
    ARCHITECTURES,
    NetworkConfig,
    autocast,
    build_network,
    compile_network,
    network_config,
)
from pixelds.learning.networks.base import PixelQNetwork

Step = Callable[[], None]


def make_batch(b: int, cfg: NetworkConfig, device: torch.device, seed: int = 0) -> tuple[torch.Tensor, ...]:
    g = torch.Generator().manual_seed(seed)
    p, s = cfg.pixels, cfg.in_hand_size
    depth = 0.03 * (torch.rand(b, p, p, generator=g) > 0.9).float()
    in_hand = 0.03 * torch.rand(b, s, s, generator=g)
    holding = torch.arange(b) % 2
    actions = torch.stack(
        [
            torch.randint(0, p, (b,), generator=g),
            torch.randint(0, p, (b,), generator=g),
            torch.randint(0, cfg.num_rotations, (b,), generator=g),
        ],
        dim=1,
    )
    targets = torch.rand(b, generator=g)
    return tuple(t.to(device) for t in (depth, in_hand, holding, actions, targets))


def greedy_step(net: PixelQNetwork, device: torch.device, amp: bool) -> Step:
    depth, in_hand, _, _, _ = make_batch(1, net.config, device)
    holding = torch.ones(1, device=device)

    def step() -> None:
        net.eval()
        with autocast(device, enabled=amp, cpu=True):
            net.greedy(depth, in_hand, holding)

    return step


def update_step(net: PixelQNetwork, batch: int, loss: str, device: torch.device, amp: bool) -> Step:
    depth, in_hand, holding, actions, targets = make_batch(batch, net.config, device)
    cfg = net.config
    expert = (actions[:, 2] * cfg.pixels + actions[:, 0]) * cfg.pixels + actions[:, 1]  # flat index in q_all
    opt = torch.optim.Adam(net.parameters(), lr=5e-6)  # thesis learning rate
    params = [p for group in opt.param_groups for p in group["params"]]

    def step() -> None:
        net.train()
        with autocast(device, enabled=amp, cpu=True):
            if loss == "ce":  # loss over all actions: softmax cross-entropy over the whole R x H x W map
                logits = net.q_all(depth, in_hand, holding).reshape(batch, -1)
                value = F.cross_entropy(logits.float(), expert)
            else:  # loss over given actions: Huber on Q of the taken actions
                value = F.smooth_l1_loss(net.q_at(depth, in_hand, holding, actions).float(), targets)
        opt.zero_grad(set_to_none=True)
        value.backward()
        torch.nn.utils.clip_grad_norm_(params, 10.0)  # as the trainer does (algo.grad_clip)
        opt.step()

    return step


def count_flops(step: Step) -> int:
    """Floating-point operations of one call of ``step`` (forward and backward), by torch's counter."""
    from torch.utils.flop_counter import FlopCounterMode

    with FlopCounterMode(display=False) as counter:
        step()
    return counter.get_total_flops()


def conv_reference_step(device: torch.device) -> Step:
    """A plain conv2d forward and backward: what the CPU's convolution kernels reach at best."""
    x = torch.randn(16, 64, 96, 96, device=device, requires_grad=True)
    conv = torch.nn.Conv2d(64, 64, 3, padding=1).to(device)

    def step() -> None:
        conv.zero_grad(set_to_none=True)
        x.grad = None
        conv(x).square().mean().backward()

    return step


def timed(
    steps: dict[str, Step], device: torch.device, repeats: int, warmup: int, stat: str = "min"
) -> dict[str, float]:
    """Best (min) or median wall time in ms of each step; steps run alternately, CUDA synchronised."""
    for _ in range(warmup):
        for fn in steps.values():
            fn()
    times: dict[str, list[float]] = {k: [] for k in steps}
    for _ in range(repeats):
        for name, fn in steps.items():
            if device.type == "cuda":
                torch.cuda.synchronize()
            start = time.perf_counter()
            fn()
            if device.type == "cuda":
                torch.cuda.synchronize()
            times[name].append(1000 * (time.perf_counter() - start))
    reduce = min if stat == "min" else statistics.median
    return {k: reduce(v) for k, v in times.items()}


class OtherLoad:
    """Share of all CPUs used by other processes between start() and share() (Linux /proc/stat)."""

    def start(self) -> None:
        self.t0, self.busy0, self.own0 = time.perf_counter(), _busy_seconds(), _own_seconds()

    def share(self) -> str:
        busy = _busy_seconds()
        if busy is None or self.busy0 is None:
            return "n/a"
        wall = time.perf_counter() - self.t0
        others = (busy - self.busy0) - (_own_seconds() - self.own0)
        return f"{100 * max(others, 0.0) / (wall * (os.cpu_count() or 1)):.0f}"


def _busy_seconds() -> float | None:
    try:
        with open("/proc/stat") as f:
            fields = [int(v) for v in f.readline().split()[1:9]]
    except OSError:
        return None
    user, nice, system, _idle, _iowait, irq, softirq, steal = fields
    return (user + nice + system + irq + softirq + steal) / os.sysconf("SC_CLK_TCK")


def _own_seconds() -> float:
    t = os.times()
    return t.user + t.system


def build(cfg: NetworkConfig, device: torch.device, args: argparse.Namespace) -> PixelQNetwork:
    torch.manual_seed(0)
    net = build_network(cfg).to(device)
    if args.compile:
        compile_network(net, dynamic=True)
    return net


def print_table(header: list[str], rows: list[list[str]]) -> None:
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(header)]
    print("| " + " | ".join(h.ljust(w) for h, w in zip(header, widths, strict=True)) + " |")
    print("|" + "|".join("-" * (w + 2) for w in widths) + "|")
    for r in rows:
        print("| " + " | ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) + " |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", choices=["cpu", "cuda"], default="cpu")
    parser.add_argument("--repeats", type=int, default=3, help="timed runs per cell")
    parser.add_argument(
        "--stat", choices=["min", "median"], default="min", help="best-of-repeats (robust to load) or median"
    )
    parser.add_argument("--warmup", type=int, default=1, help="untimed runs before each update cell")
    parser.add_argument(
        "--greedy-warmup",
        type=int,
        default=5,
        help="untimed greedy calls first (the first calls grow the heap; (c) and (d) pack their FC weight)",
    )
    parser.add_argument("--archs", nargs="+", default=list(ARCHITECTURES), choices=list(ARCHITECTURES))
    parser.add_argument("--pixels", type=int, default=90)
    parser.add_argument("--rotations", type=int, default=8)
    parser.add_argument("--batch-sizes", type=int, nargs="+", default=[16, 32])
    parser.add_argument("--amp", action="store_true", help="bf16 autocast (CUDA, and CPU: needs bf16 units)")
    parser.add_argument("--compile", action="store_true", help="torch.compile the pick and place nets")
    parser.add_argument("--threads", type=int, default=None, help="torch.set_num_threads (default: torch's)")
    parser.add_argument("--skip-loop", action="store_true", help="skip the batched-vs-loop comparison")
    parser.add_argument("--no-malloc-tuning", action="store_true", help="do not re-exec with glibc MALLOC_*")
    args = parser.parse_args()
    if not args.no_malloc_tuning and sys.platform == "linux" and "MALLOC_MMAP_MAX_" not in os.environ:
        env = {**os.environ, "MALLOC_MMAP_MAX_": "0", "MALLOC_TRIM_THRESHOLD_": str(1 << 40)}
        os.execve(sys.executable, [sys.executable, *sys.argv], env)
    if args.device == "cuda" and not torch.cuda.is_available():
        parser.error("--device cuda: no CUDA device available")
    if args.threads:
        torch.set_num_threads(args.threads)
    device = torch.device(args.device)
    name = torch.cuda.get_device_name(device) if device.type == "cuda" else platform.processor() or "cpu"
    print(
        f"device={args.device} ({name}), torch {torch.__version__}, threads={torch.get_num_threads()}, "
        f"cpus={os.cpu_count()}, pixels={args.pixels}, R={args.rotations}, "
        f"repeats={args.repeats} ({args.stat}),\n"
        f"amp={args.amp}, compile={args.compile}, MALLOC_MMAP_MAX_={os.environ.get('MALLOC_MMAP_MAX_', '-')}"
    )
    load = OtherLoad()
    reference = conv_reference_step(device)
    conv_flops = count_flops(reference)
    conv_ms = timed({"conv": reference}, device, args.repeats, args.warmup, args.stat)["conv"]
    conv_rate = conv_flops / conv_ms / 1e6  # GFLOP/s
    print(
        f"plain conv2d forward + backward: {conv_flops / 1e9:.1f} GFLOP in {conv_ms:.0f} ms "
        f"= {conv_rate:.1f} GFLOP/s"
    )

    header = ["arch", "params", "greedy ms"]
    for b in args.batch_sizes:
        header += [f"B{b} CE(all) ms", f"B{b} Huber(q_at) ms"]
    header += [f"B{args.batch_sizes[0]} CE GFLOP/s (of conv2d)", "others %"]
    rows = []
    for arch in args.archs:
        load.start()
        cfg = network_config(arch=arch, pixels=args.pixels, num_rotations=args.rotations)
        net = build(cfg, device, args)
        steps = {"greedy": greedy_step(net, device, args.amp)}
        for b in args.batch_sizes:
            for loss in ("ce", "huber"):
                steps[f"{b}{loss}"] = update_step(net, b, loss, device, args.amp)
        ms = {
            k: timed(
                {k: fn}, device, args.repeats, args.greedy_warmup if k == "greedy" else args.warmup, args.stat
            )[k]
            for k, fn in steps.items()
        }
        first = f"{args.batch_sizes[0]}ce"
        rate = count_flops(steps[first]) / ms[first] / 1e6
        row = [arch, f"{net.num_parameters() / 1e6:.2f}M", f"{ms.pop('greedy'):.1f}"]
        row += [f"{v:.0f}" for v in ms.values()]
        row += [f"{rate:.1f} ({100 * rate / conv_rate:.0f}%)", load.share()]
        rows.append(row)
        print("  done:", " | ".join(row), flush=True)
        del net, steps
    print()
    print_table(header, rows)

    if not args.skip_loop:
        arch, batch = "fcn_dynamic_pyramid", args.batch_sizes[0]
        print(f"\nrotation batching, {arch}: all R rotations as one batch vs a Python loop over rotations")
        nets = {
            mode: build(network_config(arch=arch, pixels=args.pixels, num_rotations=args.rotations,
                                      rotation_mode=mode), device, args)
            for mode in ("batched", "loop")
        }  # fmt: skip
        for what, make, warmup in (
            ("greedy (1 state)", lambda n: greedy_step(n, device, args.amp), args.greedy_warmup),
            (f"B{batch} CE update", lambda n: update_step(n, batch, "ce", device, args.amp), args.warmup),
        ):
            load.start()
            ms = timed(
                {mode: make(net) for mode, net in nets.items()}, device, args.repeats, warmup, args.stat
            )
            b, lp = ms["batched"], ms["loop"]
            print(
                f"  {what:18s} batched {b:9.1f} ms   loop {lp:9.1f} ms   loop/batched = {lp / b:.2f}x"
                f"   (others {load.share()}%)",
                flush=True,
            )


if __name__ == "__main__":
    main()
