"""The card's preview picture: episode 0's stored heightmaps in a row, each with its action drawn on.

Like everything on the card, the preview comes from the dataset itself: the first episode's frames
are read back from the parquet files, not regenerated. It is drawn on matplotlib's Agg canvas rather
than through pyplot, so rendering a card never changes a caller's matplotlib backend, and written
under a temporary name, so a crash leaves no half-written ``preview.png`` for ``pixelds push``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from pixelds.data.layout import DatasetPaths, atomic_path, parquet_files
from pixelds.errors import PixeldsError


def _as_array(table, name: str, shape: tuple[int, ...]) -> np.ndarray:
    """A fixed-shape array column as one numpy array (works with or without datasets' extension types)."""
    import pyarrow as pa

    col = table.column(name).combine_chunks()
    if isinstance(col, pa.ExtensionArray):
        col = col.storage
    while (
        pa.types.is_list(col.type)
        or pa.types.is_fixed_size_list(col.type)
        or pa.types.is_large_list(col.type)
    ):
        col = col.flatten()
    return col.to_numpy(zero_copy_only=False).reshape((len(table), *shape))


def read_episode(root: str | Path, info: dict, episode: int = 0) -> dict[str, np.ndarray]:
    """The stored frames of one episode, frame-ordered: depth, action, state, tau_star, is_last, success."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    paths = DatasetPaths(Path(root))
    eps = pa.concat_tables(
        pq.read_table(f, columns=["episode_index", "data/chunk_index", "data/file_index"])
        for f in parquet_files(paths.meta / "episodes")
    ).to_pylist()
    row = next((r for r in eps if r["episode_index"] == episode), None)
    if row is None:
        raise PixeldsError(f"{paths.root} has no episode {episode}")
    rel = info["data_path"].format(chunk_index=row["data/chunk_index"], file_index=row["data/file_index"])
    cols = ["frame_index", "observation.depth", "action", "observation.state", "tau_star", "is_last"]
    table = pq.read_table(
        paths.root / rel, columns=[*cols, "next.success"], filters=[("episode_index", "==", episode)]
    )
    table = table.sort_by("frame_index")
    depth_shape = tuple(info["features"]["observation.depth"]["shape"])
    return {
        "depth": _as_array(table, "observation.depth", depth_shape),
        "action": _as_array(table, "action", (3,)),
        "holding": table.column("observation.state").to_numpy() > 0.5,
        "tau_star": table.column("tau_star").to_numpy(),
        "is_last": table.column("is_last").to_numpy(zero_copy_only=False),
        "success": table.column("next.success").to_numpy(zero_copy_only=False),
    }


def render_preview(root: str | Path, out: str | Path, info: dict, meta: dict, max_cols: int = 8) -> Path:
    """Draw episode 0's heightmaps in a row (wrapping after ``max_cols``) with each frame's action.

    Uses matplotlib's Agg canvas directly rather than pyplot, so rendering a card never changes the
    process-wide matplotlib backend of a caller (a notebook, a training script).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from pixelds.viz.episode import draw_action

    ep = read_episode(root, info, 0)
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
