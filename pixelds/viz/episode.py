"""Pictures of episodes: camera view, heightmap with the action drawn on it, in-hand image."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass
class Frame:
    obs: dict
    info: dict
    rgb: np.ndarray
    action: np.ndarray | None  # the action taken from this state (None for the last state)


def record_expert_episode(env, seed: int) -> list[Frame]:
    """Follow the expert from ``reset(seed)`` to the end of the episode, keeping every state."""
    obs, info = env.reset(seed=seed)
    frames = [Frame(obs, info, env.world.render_rgb(), None)]
    done = False
    while not done:
        action = info["expert_action"]
        frames[-1].action = action
        obs, _, terminated, truncated, info = env.step(action)
        frames.append(Frame(obs, info, env.world.render_rgb(), None))
        done = terminated or truncated
    return frames


def draw_action(ax, action: np.ndarray, num_rotations: int, holding: bool) -> None:
    row, col, rot = (int(v) for v in action)
    theta = rot * math.pi / num_rotations
    # imshow puts rows down and columns right; the jaw axis (cos, sin) in (row, col) is drawn as such.
    dr, dc = 6 * math.cos(theta), 6 * math.sin(theta)
    color = "#ff3b30" if not holding else "#34c759"
    ax.plot([col - dc, col + dc], [row - dr, row + dr], color=color, lw=2)
    ax.plot([col], [row], marker="o", color=color, ms=4)


def save_episode_figure(
    frames: list[Frame], out: str | Path, title: str = "", num_rotations: int = 8
) -> Path:
    """One row per state: camera, heightmap (+ next action), in-hand image."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    if out.parent and not out.parent.exists():
        raise FileNotFoundError(f"output folder {out.parent} does not exist")
    n = len(frames)
    vmax = max(0.05, max(float(f.obs["depth"].max()) for f in frames))
    fig, axes = plt.subplots(n, 3, figsize=(9, 2.7 * n), squeeze=False)
    for t, (f, row) in enumerate(zip(frames, axes, strict=True)):
        holding = bool(f.obs["holding"])
        tau = f.info["tau_star"]
        row[0].imshow(f.rgb)
        row[0].set_title(f"step {t}  tau*={tau}" + ("  SUCCESS" if f.info["success"] else ""), fontsize=9)
        row[1].imshow(f.obs["depth"], cmap="viridis", vmin=0, vmax=vmax)
        label = "heightmap"
        if f.action is not None:
            draw_action(row[1], f.action, num_rotations, holding)
            label += f"  next: {'place' if holding else 'pick'} {f.action.tolist()}"
        row[1].set_title(label, fontsize=9)
        row[2].imshow(f.obs["in_hand"], cmap="viridis", vmin=0, vmax=vmax)
        row[2].set_title("in-hand" + (" (holding)" if holding else " (empty)"), fontsize=9)
        for ax in row:
            ax.set_xticks([])
            ax.set_yticks([])
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    fig.savefig(out, dpi=80)
    plt.close(fig)
    return out
