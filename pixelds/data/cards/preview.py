"""The card's preview picture: episode 0's stored heightmaps in a row, each with its action drawn on.

Like everything on the card, the preview comes from the dataset itself: the first episode's frames
are read back from the parquet files, not regenerated. It is drawn on matplotlib's Agg canvas rather
than through pyplot, so rendering a card never changes a caller's matplotlib backend, and written
under a temporary name, so a crash leaves no half-written ``preview.png`` for ``pixelds push``.
"""

from __future__ import annotations

import math
from pathlib import Path

from pixelds.atomic import atomic_path
from pixelds.data.reading import read_episode


def render_preview(root: str | Path, out: str | Path, info: dict, meta: dict, max_cols: int = 8) -> Path:
    """Draw episode 0's heightmaps in a row (wrapping after ``max_cols``) with each frame's action.

    Uses matplotlib's Agg canvas directly rather than pyplot, so rendering a card never changes the
    process-wide matplotlib backend of a caller (a notebook, a training script).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from pixelds.viz.episode import draw_action

    frames = read_episode(root, info, 0, ["observation.depth", "action", "observation.state", "tau_star",
                                          "is_last", "next.success"])  # fmt: skip
    ep = {
        "depth": frames["observation.depth"],
        "action": frames["action"],
        "holding": frames["observation.state"][:, 0] > 0.5,
        "tau_star": frames["tau_star"][:, 0],
        "is_last": frames["is_last"][:, 0],
        "success": frames["next.success"][:, 0],
    }
    n = len(ep["depth"])
    cols = min(n, max_cols)
    rows = math.ceil(n / cols)
    vmax = max(0.05, float(ep["depth"].max()))
    num_rotations = int(meta["env_config"]["num_rotations"])
    fig = Figure(figsize=(2.1 * cols, 2.4 * rows + 0.4))
    FigureCanvasAgg(fig)
    for t in range(n):
        ax = fig.add_subplot(rows, cols, t + 1)
        ax.imshow(ep["depth"][t], cmap="viridis", vmin=0.0, vmax=vmax)
        holding = bool(ep["holding"][t])
        if ep["is_last"][t]:
            what = "goal reached" if ep["success"][t] else "final state"
        else:
            draw_action(ax, ep["action"][t], num_rotations, holding)
            r, c, rot = (int(v) for v in ep["action"][t])
            what = f"{'place' if holding else 'pick'} ({r}, {c}, {rot})"
        ax.set_title(f"t={t}  tau*={int(ep['tau_star'][t])}\n{what}", fontsize=8)
        ax.set_xticks([])
        ax.set_yticks([])
    seed = meta["seeds"]["kept"][0] if meta["seeds"]["kept"] else "?"
    fig.suptitle(
        f"{meta['generation']['task']}: episode 0 (seed {seed}), heightmaps 0-{vmax:.2f} m", fontsize=9
    )
    fig.tight_layout()
    out = Path(out)
    with atomic_path(out) as tmp:
        fig.savefig(tmp, format="png", dpi=80)
    return out
