"""Evaluation: greedy policies on held-out seeds, and offline agreement with a dataset's expert.

Online results use LeRobot's keys where they fit (``pc_success``, ``avg_sum_reward``, ``n_episodes``)
plus per-episode records (seed, success, steps, discounted return). Seeds must come from the
evaluation range (:mod:`pixelds.env.seeds`), which no dataset or training episode ever uses.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch

from pixelds.env.seeds import check_eval_seed_start

if TYPE_CHECKING:
    from pixelds.learning.networks import PixelQNetwork

Policy = Callable[[dict, dict, object], np.ndarray]  # (obs, info, env) -> action


def greedy_policy(net: PixelQNetwork, device: torch.device) -> Policy:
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
    trace: bool = False,
) -> dict:
    """Roll ``policy`` out once per seed; a summary dict with per-episode records.

    ``trace`` adds each episode's steps (state facts, action, expert action, tau* before and after) to its
    record, which :func:`classify_failures` reads.
    """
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
        steps_trace = []
        while not done:
            action = np.asarray(policy(obs, info, env), dtype=np.int64)
            before = (obs, info)
            obs, reward, terminated, truncated, info = env.step(action)
            if trace:
                steps_trace.append(_trace_step(before, action, obs, info))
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
                **({"trace": steps_trace} if trace else {}),
            }
        )
    if video is not None and frames:
        write_video(frames, Path(video))
    return summarize(records)


class Evaluator:
    """Greedy episodes of a network (or any policy) on held-out seeds of one task and env setup: the
    trainer's test and selection evaluations and ``pixelds eval`` all run here. Each run gets a fresh
    env, so what one evaluation saw never touches the next."""

    def __init__(self, task: str, env_options: dict, device: torch.device, gamma: float = 0.5):
        self.task, self.env_options, self.device, self.gamma = task, dict(env_options), device, gamma

    def run(self, policy: PixelQNetwork | Policy, seed_start: int, episodes: int, **options: object) -> dict:
        """``policy`` (a network acts greedily) on seeds ``seed_start ..``; ``options`` go to
        :func:`run_episodes` (video, trace)."""
        import pixelds
        from pixelds.learning.networks import PixelQNetwork

        net = policy if isinstance(policy, PixelQNetwork) else None
        was_training = net is not None and net.training
        env = pixelds.make(self.task, **self.env_options)
        try:
            if net is not None:
                net.eval()
                policy = greedy_policy(net, self.device)
            seeds = list(range(seed_start, seed_start + episodes))
            return run_episodes(env, policy, seeds, gamma=self.gamma, **options)
        finally:
            if was_training:
                net.train()
            env.close()


class Selection:
    """The best network on the selection seeds so far (ties go to the later one), the network a run
    with ``eval.valid_episodes`` reports instead of its last. The test seeds never influence it."""

    def __init__(self, evaluator: Evaluator, episodes: int, seed_start: int):
        self.evaluator, self.episodes, self.seed_start = evaluator, episodes, seed_start
        self.best: PixelQNetwork | None = None
        self.scored_updates: int | None = None  # updates of the network scored last

    @property
    def enabled(self) -> bool:
        return self.episodes > 0

    def consider(self, net: PixelQNetwork, state) -> float | None:
        """Score ``net`` (once per update count) and keep a copy if it is the best; the score, or None
        when there was nothing new to score. ``state`` holds the best score and when it was made."""
        import copy

        if not self.enabled or self.scored_updates == state.updates:
            return None
        score = self.evaluator.run(net, self.seed_start, self.episodes)["pc_success"] / 100.0
        self.scored_updates = state.updates
        if state.best_valid is None or score >= state.best_valid:
            state.best_valid, state.best_episode, state.best_updates = score, state.episode, state.updates
            self.best = copy.deepcopy(net).eval()
        return score


def final_evaluation(
    evaluator: Evaluator,
    cfg,
    net: PixelQNetwork,
    selection: Selection,
    state,
    checkpoint: Path,
    last: str = "last",
) -> dict:
    """The test-seed evaluation of the network a run reports (``network``: the best on the selection
    seeds, else ``net``, named ``last``: "last", or "ema" for a moving average; ``checkpoint``: its
    folder), with the expert on the same seeds; with selection, ``net``'s test score beside it. ``cfg``
    is the run's config, ``state`` its counters."""
    ev = cfg.eval
    if ev.final_episodes <= 0:
        return {"n_episodes": 0}
    best = selection.best
    summary = evaluator.run(net if best is None else best, ev.seed_start, ev.final_episodes)
    expert = evaluator.run(expert_policy, ev.seed_start, ev.final_episodes)
    summary["expert"] = {k: v for k, v in expert.items() if k != "episodes"}
    summary["task"] = cfg.task
    last_folder = checkpoint / "ema" if last == "ema" else checkpoint
    summary["network"] = last if best is None else "best"
    summary["checkpoint"] = str(last_folder if best is None else checkpoint / "best")
    if best is not None:
        # When the last network is the selected one, its test score is already known.
        same = state.best_updates == state.updates
        last_score = summary if same else evaluator.run(net, ev.seed_start, ev.final_episodes)
        summary["selection"] = {
            "episode": state.best_episode, "updates": state.best_updates, "valid_success": state.best_valid,
            "valid_episodes": ev.valid_episodes, "valid_seed_start": ev.valid_seed_start,
            "last_pc_success": last_score["pc_success"], "last_checkpoint": str(last_folder),
        }  # fmt: skip
    return summary


def _trace_step(before: tuple[dict, dict], action: np.ndarray, obs: dict, info: dict) -> dict:
    obs0, info0 = before
    row, col = int(action[0]), int(action[1])
    return {
        "holding": int(obs0["holding"]),
        "action": action.tolist(),
        "expert": np.asarray(info0["expert_action"]).tolist(),
        "height": float(obs0["depth"][row, col]),
        "tau": int(info0["tau_star"]),
        "tau_next": int(info["tau_star"]),
        "holding_next": int(obs["holding"]),
        "invalid_next": bool(info["invalid"]),
    }


# Failure modes, by the first step that did not bring the goal one step closer (tau* not reduced by one).
FAILURE_MODES = {
    "pick_empty": "pick at a pixel with no object",
    "pick_missed": "pick on an object that did not grasp it",
    "pick_wrong_object": "grasped an object, but not one that a shortest plan picks now",
    "place_rotation": "place within 3 px of the expert's but at a yaw 2+ steps off",
    "place_offset": "place within 3 px of the expert's at its yaw, still no progress (spacing, overhang)",
    "place_elsewhere": "place more than 3 px from the expert's",
    "invalid": "the step made the scene invalid (a roof toppled, an object left the workspace)",
}


def classify_failures(records: list[dict], num_rotations: int) -> dict:
    """Count the failed episodes of traced ``records`` by :data:`FAILURE_MODES`, and the loops.

    A *loop* is a failed, truncated episode in which the scene came back to a tau* it had before after
    a pick and a place (the policy put an object back where it had been, or somewhere as good).
    ``at_tau`` gives, per mode, the tau* of the state where it happened: which decision of the plan
    fails (the first pick of a task, a later one) is often the question.
    """
    counts = dict.fromkeys(FAILURE_MODES, 0)
    at_tau: dict[str, dict[int, int]] = {}
    loops = 0
    failed = [r for r in records if not r["success"]]
    for rec in failed:
        steps = rec["trace"]
        first = next((s for s in steps if s["tau_next"] < 0 or s["tau_next"] >= s["tau"]), None)
        if first is None:
            continue  # ran out of steps while still progressing
        mode = _failure_mode(first, num_rotations)
        counts[mode] += 1
        by_tau = at_tau.setdefault(mode, {})
        by_tau[first["tau"]] = by_tau.get(first["tau"], 0) + 1
        taus = [s["tau"] for s in steps if not s["holding"]]
        if not rec["invalid"] and len(taus) > len(set(taus)):
            loops += 1
    at_tau = {m: dict(sorted(t.items(), reverse=True)) for m, t in at_tau.items()}
    return {
        "failed": len(failed),
        "episodes": len(records),
        "modes": counts,
        "at_tau": at_tau,
        "loops": loops,
    }


def _failure_mode(step: dict, num_rotations: int) -> str:
    if step["invalid_next"]:
        return "invalid"
    action, expert = np.asarray(step["action"]), np.asarray(step["expert"])
    if not step["holding"]:
        if step["height"] < 0.002:
            return "pick_empty"
        return "pick_missed" if not step["holding_next"] else "pick_wrong_object"
    if (expert < 0).any() or np.abs(action[:2] - expert[:2]).max() > 3:
        return "place_elsewhere"
    drot = abs(int(action[2]) - int(expert[2])) % num_rotations
    return "place_rotation" if min(drot, num_rotations - drot) >= 2 else "place_offset"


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
    net: PixelQNetwork, root: Path, split: str, device: torch.device, gamma: float, batch: int = 32
) -> dict:
    """Agreement of the greedy action with the dataset expert's, and Q's error against gamma ** tau*."""
    from pixelds.data.reading import load_dataset_episodes
    from pixelds.learning.networks import argmax_actions

    data = load_dataset_episodes(Path(root))
    wanted = set(data.meta["split"][f"{split}_episodes"])
    rows = [i for e, (a, b) in enumerate(data.episodes()) if e in wanted for i in range(a, b - 1)]
    rows = [i for i in rows if (data.expert_action[i] >= 0).all()]
    if not rows:
        counts = {k: len(data.meta["split"][f"{k}_episodes"]) for k in ("train", "valid")}
        why = (
            "every tenth seed goes to valid, so a small dataset may have none there"
            if not wanted
            else "none of its frames has an expert action"
        )
        raise ValueError(
            f"no labelled frames in the {split!r} split ({counts['train']} train / {counts['valid']} "
            f"valid episodes; {why})"
        )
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
