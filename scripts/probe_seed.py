"""Probe the first updates of one seed: what the loss terms, the maps and the layers do.

Runs ``--updates`` offline updates of an algorithm on a small expert dataset through the product's
trainer (same initialisation, buffer and update as a real run) and every ``--every`` updates prints:
the cross-entropy and value losses, the gradient norm each term alone sends into the network, the
pick Q map's spread and the value range it spans, and for every decoder level of the pick network the
share of its pre-activations above zero (a level at 0% is switched off: no gradient passes it).

    .venv/bin/python scripts/probe_seed.py --seed 1 --algo adet_qstar --lr 3e-4 --temperature 0.1

The format-1 network's arm of results/seed_check/probe_seed1.md runs at git tag v0.1.0 (``--v1-activations``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
from pathlib import Path

import torch

from pixelds.learning import losses
from pixelds.learning.algorithms import TensorBatch
from pixelds.learning.config import TrainConfig
from pixelds.learning.datasets import prepare_datasets
from pixelds.learning.trainer import Trainer, batch_size_for
from pixelds.typed_config import from_dict


def grad_norm(loss: torch.Tensor, params: list[torch.Tensor]) -> float:
    grads = torch.autograd.grad(loss, params, retain_graph=True, allow_unused=True)
    return math.sqrt(sum(float(g.square().sum()) for g in grads if g is not None))


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--task", default="block_stacking")
    p.add_argument("--arch", default="equi_unet")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--algo", default="adet_qstar")
    p.add_argument("--lr", type=float, default=3e-4)
    p.add_argument("--ce-weight", type=float, default=0.1)
    p.add_argument("--temperature", type=float, default=1.0)
    p.add_argument(
        "--zero-head", action="store_true", help="a candidate fix: start both Q heads at zero (equi_unet)"
    )
    p.add_argument("--updates", type=int, default=150)
    p.add_argument("--every", type=int, default=25)
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--datasets", default="outputs/datasets")
    p.add_argument("--json", default=None, help="append the rows as one JSON line here")
    args = p.parse_args()
    torch.set_num_threads(1)
    network = {"arch": args.arch}
    dataset = Path(args.datasets) / f"seedcheck_{args.task}_{args.episodes}"
    cfg = from_dict(
        TrainConfig,
        {
            "task": args.task,
            "seed": args.seed,
            "threads": 1,
            "network": network,
            "algo": {
                "name": args.algo,
                "lr": args.lr,
                "ce_weight": args.ce_weight,
                "temperature": args.temperature,
            },
            "datasets": [{"path": str(dataset), "generate": {"episodes": args.episodes, "workers": 1}}],
        },
    )
    with tempfile.TemporaryDirectory() as tmp:
        trainer = Trainer(cfg, Path(tmp) / "run", progress=False)
        trainer._build_buffer(prepare_datasets(cfg, progress=False))
        net, algo = trainer.net, trainer.algo
        if args.zero_head:
            with torch.no_grad():
                for head in (net.pick.head.conv, net.place.head.conv):
                    head.weights.zero_()
                    if head.bias is not None:
                        head.bias.zero_()
        params = [q for g in trainer.opt.param_groups for q in g["params"]]
        levels: dict[int, torch.Tensor] = {}
        for i, conv in enumerate(net.pick.up):
            conv.register_forward_hook(lambda _m, _i, out, i=i: levels.__setitem__(i, out.detach()))
        # What the head reads: the top decoder level after its activation and FiLM (flat = switched off).
        net.pick.head.register_forward_pre_hook(lambda _m, inp: levels.__setitem__(-1, inp[0].detach()))
        rows = []
        uniform = math.log(cfg.network.num_rotations * cfg.network.pixels**2)
        for update in range(args.updates + 1):
            if update % args.every == 0:
                batch = trainer.buf.sample(batch_size_for(algo, cfg), expert_fraction=0.5)
                b = TensorBatch.from_numpy(batch, trainer.device)
                q_map = net.q_all(b.depth, b.in_hand, b.holding)
                ce = losses.cross_entropy(q_map, b.expert_action, args.temperature).mean()
                idx = b.action[:, 2] * q_map.shape[2] * q_map.shape[3] + b.action[:, 0] * q_map.shape[3]
                q_sa = q_map.reshape(len(q_map), -1).gather(1, (idx + b.action[:, 1]).unsqueeze(1)).squeeze(1)
                value = losses.qstar_loss(q_sa, b.tau_next, cfg.algo.gamma).mean()
                pick = ~b.holding.bool()
                with torch.no_grad():
                    net.pick(b.depth[pick] / cfg.network.height_scale, None, None)
                flat = q_map.detach().reshape(len(q_map), -1)
                row = {
                    "update": update,
                    "ce": float(ce),
                    "value": float(value),
                    "grad_value": grad_norm(value, params),
                    "grad_ce_weighted": grad_norm(cfg.algo.ce_weight * ce, params),
                    "q_std": float(flat.std(dim=1).mean()),
                    "q_range": float((flat.amax(1) - flat.amin(1)).mean()),
                    "q_expert_minus_max": float(
                        (q_sa - flat.amax(1)).mean()
                    ),  # 0: the expert's is the arg-max
                    "levels_positive": [
                        round(float((levels[i] > 0).float().mean()), 3) for i in range(len(net.pick.up))
                    ],
                    "top_level_std": float(levels[-1].std()),
                    "top_level_positive": float((levels[-1] > 0).float().mean()),
                }
                rows.append(row)
                print(
                    f"update {update:4d}  CE {row['ce']:6.2f} (uniform {uniform:.2f})  "
                    f"value {row['value']:.4f}  "
                    f"|grad| value {row['grad_value']:.3f} / w*CE {row['grad_ce_weighted']:.3f}  "
                    f"Q std {row['q_std']:.3f} range {row['q_range']:.2f}  "
                    f"conv>0 {row['levels_positive']}  top std {row['top_level_std']:.3f} "
                    f">0 {row['top_level_positive']:.2f}",
                    flush=True,
                )
            if update < args.updates:
                net.train()
                trainer._update(algo)
    if args.json:
        with open(args.json, "a") as f:
            f.write(json.dumps({"args": vars(args), "rows": rows}) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
