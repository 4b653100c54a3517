"""Probe trained networks on a dataset's expert states: which primitive is wrong, and which layer is off.

For each run (or network folder) prints, separately for pick states and place states: the
cross-entropy of the expert's action under the map, top-1 agreement with the expert, the share of the
map's actions scored above the expert's (a value-only network's cross-entropy says little), and for every
decoder level of that primitive's network the share of its outputs above zero and their spread, plus
what the Q head reads (a level near 0% positive or with a tiny spread passes almost no gradient).

    .venv/bin/python scripts/studies/probe_trained.py RUN_A RUN_B \
        --dataset outputs/datasets/finetune_house_building_4
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
import torch

from pixelds.data.reading import read_episode
from pixelds.learning import losses
from pixelds.learning.networks.base import argmax_actions
from pixelds.learning.policy import states_to_tensors
from pixelds.policies import load_policy


def expert_states(dataset: Path, episodes: int) -> list[dict]:
    info = json.loads((dataset / "meta/info.json").read_text())
    names = ["observation.depth", "observation.in_hand", "observation.state", "action_expert", "is_last"]
    states = []
    for e in range(min(episodes, info["total_episodes"])):
        f = read_episode(dataset, info, e, names)
        for i in np.flatnonzero(~f["is_last"].reshape(-1)):
            states.append(
                {
                    "depth": f["observation.depth"][i],
                    "in_hand": f["observation.in_hand"][i],
                    "holding": float(f["observation.state"][i, 0]),
                    "expert": f["action_expert"][i],
                }
            )
    return states


@torch.no_grad()
def probe(run: str, states: list[dict]) -> dict:
    policy = load_policy(run)
    net = policy.network.eval()
    out = {}
    for prim, holding in (("pick", 0.0), ("place", 1.0)):
        sub = [s for s in states if s["holding"] == holding]
        sub_net = getattr(net, prim)
        levels: dict[int, torch.Tensor] = {}

        def keep(i: int, levels: dict[int, torch.Tensor] = levels):
            return lambda _m, _i, out: levels.__setitem__(i, out.detach().clone())

        hooks = [conv.register_forward_hook(keep(i)) for i, conv in enumerate(sub_net.up)]
        hooks.append(
            sub_net.head.register_forward_pre_hook(lambda _m, inp, lv=levels: lv.__setitem__(-1, inp[0]))
        )
        depth, in_hand, hold = states_to_tensors(sub, policy.device)
        q = net.q_all(depth, in_hand, hold)
        for h in hooks:
            h.remove()
        expert = torch.as_tensor(np.stack([s["expert"] for s in sub]))
        chosen, _ = argmax_actions(q)
        q_expert = q[torch.arange(len(sub)), expert[:, 2], expert[:, 0], expert[:, 1]]
        flat = q.flatten(1)
        above = (flat > q_expert[:, None]).float().mean(dim=1)
        n_levels = len(sub_net.up)
        out[prim] = {
            "states": len(sub),
            "ce": float(losses.cross_entropy(q, expert).mean()),
            "top1": float((chosen == expert).all(dim=1).float().mean()),
            "above_expert": float(above.mean()),
            "q_expert": float(q_expert.mean()),
            "q_max": float(flat.amax(dim=1).mean()),
            "levels_positive": [round(float((levels[i] > 0).float().mean()), 3) for i in range(n_levels)],
            "levels_std": [round(float(levels[i].std()), 4) for i in range(n_levels)],
            "head_input_positive": round(float((levels[-1] > 0).float().mean()), 3),
            "head_input_std": round(float(levels[-1].std()), 4),
            "uniform_ce": math.log(q[0].numel()),
        }
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", nargs="+", help="run folders or network folders")
    p.add_argument("--dataset", required=True, help="a pixelds dataset folder (its expert states)")
    p.add_argument("--episodes", type=int, default=50)
    a = p.parse_args()
    torch.set_num_threads(1)
    states = expert_states(Path(a.dataset), a.episodes)
    for run in a.runs:
        r = probe(run, states)
        for prim, row in r.items():
            print(
                f"{run}  {prim:5s} ({row['states']} states)  CE {row['ce']:.2f} "
                f"(uniform {row['uniform_ce']:.2f})  top-1 {100 * row['top1']:.0f}%  "
                f"above expert {100 * row['above_expert']:.1f}%  "
                f"Q expert / max {row['q_expert']:.3f} / {row['q_max']:.3f}  "
                f"levels >0 {row['levels_positive']}  std {row['levels_std']}  "
                f"head input >0 {row['head_input_positive']} std {row['head_input_std']}",
                flush=True,
            )


if __name__ == "__main__":
    main()
