"""Evaluation: greedy policies on held-out seeds, and offline agreement with a dataset's expert.

Online results use LeRobot's keys where they fit (``pc_success``, ``avg_sum_reward``, ``n_episodes``)
plus per-episode records (seed, success, steps, discounted return). Seeds must come from the
evaluation range (:mod:`pixelds.data.seeds`), which no dataset or training episode ever uses.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from pixelds.data.seeds import check_eval_seed_start

Policy = Callable[[dict, dict, object], np.ndarray]  # (obs, info, env) -> action


def greedy_policy(net, device: torch.device) -> Policy:
    from pixelds.learning.policy import states_to_tensors

    @torch.no_grad()
    def act(obs, info, env):
        depth, in_hand, holding = states_to_tensors([obs], device)
        actions, _ = net.greedy(depth, in_hand, holding)
        return actions[0].cpu().numpy()

    return act


def expert_policy(obs, info, env) -> np.ndarray:
    return info["expert_action"]


def random_policy_factory(seed: int) -> Policy:
    rng = np.random.default_rng(seed)

    def act(obs, info, env):
        return rng.integers(0, env.action_space.nvec)

    return act


def run_episodes(
    env,
    policy: Policy,
    seeds: list[int],
    gamma: float = 0.5,
    video: str | Path | None = None,
    video_episodes: int = 3,
    check_seeds: bool = True,
) -> dict:
    """Roll ``policy`` out once per seed; a summary dict with per-episode records."""
    if check_seeds and seeds:
        check_eval_seed_start(min(seeds), 1)
    frames: list[np.ndarray] = []
    records = []
    for k, seed in enumerate(seeds):
        obs, info = env.reset(seed=int(seed))
        record_video = video is not None and k < video_episodes
        if record_video:
            frames.append(env.world.render_rgb())
        total = discounted = 0.0
        steps = 0
        done = False
        while not done:
            obs, reward, terminated, truncated, info = env.step(
                np.asarray(policy(obs, info, env), dtype=np.int64)
            )
            total += reward
            discounted += gamma**steps * reward
            steps += 1
            done = terminated or truncated
            if record_video:
                frames.append(env.world.render_rgb())
        records.append(
            {
                "seed": int(seed),
                "success": bool(info["success"]),
                "steps": steps,
                "sum_reward": float(total),
                "discounted_return": float(discounted),
                "invalid": bool(info["invalid"]),
            }
        )
    if video is not None and frames:
        write_video(frames, Path(video))
    return summarize(records)


def summarize(records: list[dict]) -> dict:
    n = len(records)
    succ = [r["success"] for r in records]
    return {
        "n_episodes": n,
        "pc_success": 100.0 * float(np.mean(succ)) if n else 0.0,
        "avg_sum_reward": float(np.mean([r["sum_reward"] for r in records])) if n else 0.0,
        "avg_discounted_return": float(np.mean([r["discounted_return"] for r in records])) if n else 0.0,
        "mean_steps": float(np.mean([r["steps"] for r in records])) if n else 0.0,
        "mean_steps_successful": float(np.mean([r["steps"] for r in records if r["success"]]))
        if any(succ)
        else None,
        "episodes": records,
    }


def write_video(frames: list[np.ndarray], path: Path, fps: int = 2) -> None:
    import imageio.v2 as imageio

    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == ".gif":
        imageio.mimsave(path, frames, duration=1.0 / fps, loop=0)
    elif path.suffix.lower() == ".mp4":
        imageio.mimsave(path, frames, fps=fps, macro_block_size=1)
    else:
        raise ValueError(f"--video must end in .gif or .mp4, got {path.name}")


@torch.no_grad()
def evaluate_offline(
    net, root: Path, split: str, device: torch.device, gamma: float, batch: int = 32
) -> dict:
    """Agreement of the greedy action with the dataset expert's, and Q's error against gamma ** tau*."""
    from pixelds.learning.networks import argmax_actions
    from pixelds.learning.prefill import load_dataset_episodes

    data = load_dataset_episodes(Path(root))
    wanted = set(data.meta["split"][f"{split}_episodes"])
    rows = [i for e, (a, b) in enumerate(data.episodes()) if e in wanted for i in range(a, b - 1)]
    rows = [i for i in rows if (data.expert_action[i] >= 0).all()]
    if not rows:
        raise ValueError(f"no labelled frames in the {split!r} split")
    top1 = near = 0
    q_err = []
    for k in range(0, len(rows), batch):
        idx = np.asarray(rows[k : k + batch])
        depth = torch.as_tensor(data.depth[idx], device=device)
        in_hand = torch.as_tensor(data.in_hand[idx], device=device)
        holding = torch.as_tensor(data.holding[idx], device=device)
        q = net.q_all(depth, in_hand, holding).float()
        pred, qmax = argmax_actions(q)
        pred = pred.cpu().numpy()
        exp = data.expert_action[idx]
        top1 += int((pred == exp).all(axis=1).sum())
        r = q.shape[1]
        drot = np.abs(pred[:, 2] - exp[:, 2])
        drot = np.minimum(drot, r - drot)
        near += int(((np.abs(pred[:, :2] - exp[:, :2]).max(axis=1) <= 1) & (drot <= 1)).sum())
        # Q of the expert action should be V*(s) = gamma ** (tau* - 1).
        tau = data.tau[idx]
        v_star = np.where(tau > 0, gamma ** (np.maximum(tau, 1) - 1.0), 1.0)
        q_exp = net.q_at(depth, in_hand, holding, torch.as_tensor(exp, device=device)).float().cpu().numpy()
        q_err.extend((q_exp - v_star).tolist())
    n = len(rows)
    err = np.asarray(q_err)
    return {
        "split": split,
        "n_frames": n,
        "top1_agreement": top1 / n,
        "within_one_pixel_and_rotation": near / n,
        "q_expert_mae": float(np.abs(err).mean()),
        "q_expert_bias": float(err.mean()),
    }
