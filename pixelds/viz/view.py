"""One dataset episode as a self-contained HTML page: every step's heightmap with the executed and the
expert's action drawn on it, the in-hand image, tau*, reward and outcome; with a policy, also what it
thinks: its Q map (best rotation per pixel), its greedy action, the expert action's Q, rank and
probability under the map's softmax (temperature 1). Pictures are inline PNGs, so the page is one
file to open or send.

LeRobot's viewers plot camera features and 1-D vectors; this is the view of our heightmaps and pixel
actions that they do not give.
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
from pathlib import Path

import numpy as np

from pixelds.data.reading import read_episode
from pixelds.errors import PixeldsError

SCALE = 3  # screen pixels per heightmap pixel
COLOURS = {"executed": "#ff3b30", "expert": "#ffffff", "policy": "#00e5ff"}


def _png(values: np.ndarray, cmap: str, vmin: float, vmax: float) -> str:
    """A 2-D array as a colour-mapped PNG data URI (one image pixel per array element)."""
    from matplotlib import colormaps
    from PIL import Image

    span = max(vmax - vmin, 1e-12)
    rgba = colormaps[cmap](np.clip((values - vmin) / span, 0.0, 1.0), bytes=True)
    buf = io.BytesIO()
    Image.fromarray(rgba[..., :3]).save(buf, format="PNG", optimize=True)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode()


def _marker(action, num_rotations: int, role: str, dashed: bool = False) -> str:
    """The gripper at ``action``: a line along its jaw axis and a dot at the centre (SVG, pixel units)."""
    row, col, rot = (int(v) for v in action)
    theta = rot * math.pi / num_rotations
    dr, dc = 6 * math.cos(theta), 6 * math.sin(theta)  # the jaw axis in (row, col), as in the pictures
    y, x = row + 0.5, col + 0.5
    dash = ' stroke-dasharray="2 1.5"' if dashed else ""
    colour = COLOURS[role]
    width = 2.6 if role == "executed" else 1.2  # wider, so it still shows under a policy that agrees
    return (
        f'<line x1="{x - dc:.2f}" y1="{y - dr:.2f}" x2="{x + dc:.2f}" y2="{y + dr:.2f}" stroke="{colour}" '
        f'stroke-width="{width}"{dash}/><circle cx="{x:.2f}" cy="{y:.2f}" r="1.3" fill="{colour}"/>'
    )


def _map(uri: str, size: int, overlays: list[str], title: str) -> str:
    px, alt = size * SCALE, html.escape(title)
    return (
        f'<figure><div class="map" style="width:{px}px;height:{px}px"><img src="{uri}" alt="{alt}">'
        f'<svg viewBox="0 0 {size} {size}">{"".join(overlays)}</svg></div>'
        f"<figcaption>{html.escape(title)}</figcaption></figure>"
    )


def _fmt(action) -> str:
    return "(" + ", ".join(str(int(v)) for v in action) + ")"


def policy_view(policy, depth: np.ndarray, in_hand: np.ndarray, holding: bool, expert) -> dict:
    """What the policy thinks of one state: its Q map, greedy action, and the expert action's standing."""
    q = policy.q_values({"depth": depth, "in_hand": in_hand, "holding": holding})  # (R, H, W)
    flat = q.reshape(-1)
    best = int(flat.argmax())
    _, h, w = q.shape
    out = {
        "q": q,
        "action": np.array([best % (h * w) // w, best % w, best // (h * w)]),
        "q_max": float(flat[best]),
    }
    if expert is not None:
        e = int(expert[2]) * h * w + int(expert[0]) * w + int(expert[1])
        logits = flat.astype(np.float64) - flat.max()
        out.update(
            q_expert=float(flat[e]),
            rank=int((flat > flat[e]).sum()) + 1,  # 1: the expert's action is the arg-max
            p_expert=float(np.exp(logits[e]) / np.exp(logits).sum()),  # softmax at temperature 1
        )
    return out


def _table(facts: list[tuple[str, str]]) -> str:
    return (
        "<table>"
        + "".join(f"<tr><th>{html.escape(k)}</th><td>{html.escape(v)}</td></tr>" for k, v in facts)
        + "</table>"
    )


def _step(f: dict, t: int, num_rotations: int, vmax: float, policy) -> tuple[str, bool | None]:
    """One step's section, and whether the policy's greedy action is the expert's (None: no comparison)."""
    last = bool(f["is_last"][t, 0])
    holding = bool(f["observation.state"][t, 0] > 0.5)
    depth, in_hand = f["observation.depth"][t], f["observation.in_hand"][t]
    executed, expert = f["action"][t], f["action_expert"][t]
    expert = expert if (expert >= 0).all() else None
    overlays = [] if last else [_marker(executed, num_rotations, "executed")]
    if expert is not None and (last or not np.array_equal(expert, executed)):
        overlays.append(_marker(expert, num_rotations, "expert", dashed=True))
    facts = [("tau*", str(int(f["tau_star"][t, 0]))), ("gripper", "holding" if holding else "empty")]
    if last:
        facts.append(("state", "goal reached" if f["next.success"][t, 0] else "final state"))
    else:
        who = "the expert's" if f["is_expert"][t, 0] else "not the expert's"
        reward = f"{float(f['next.reward'][t, 0]):g}" + (", goal reached" if f["next.success"][t, 0] else "")
        facts += [
            ("executed", f"{'place' if holding else 'pick'} {_fmt(executed)}, {who}"),
            ("reward", reward),
        ]
    if expert is not None:
        facts.append(("expert", _fmt(expert)))
    q_figure, agrees = "", None
    if policy is not None:
        pv = policy_view(policy, depth, in_hand, holding, expert)
        overlays.append(_marker(pv["action"], num_rotations, "policy"))
        best_rot = pv["q"].max(axis=0)
        lo, hi = float(best_rot.min()), float(best_rot.max())
        marks = [_marker(pv["action"], num_rotations, "policy")]
        if expert is not None:
            marks.append(_marker(expert, num_rotations, "expert", dashed=True))
        caption = f"policy Q, best rotation per pixel ({lo:.3f} .. {hi:.3f})"
        q_figure = _map(_png(best_rot, "magma", lo, hi), len(depth), marks, caption)
        facts.append(("policy", f"{_fmt(pv['action'])}, Q {pv['q_max']:.3f}"))
        if expert is not None:
            agrees = bool(np.array_equal(pv["action"], expert))
            standing = (
                f"Q {pv['q_expert']:.3f}, rank {pv['rank']:,} of {pv['q'].size:,}, "
                f"softmax p {pv['p_expert']:.3f}"
            )
            facts.append(("expert under the policy", standing + (" (agrees)" if agrees else "")))
    figures = (
        _map(_png(depth, "viridis", 0.0, vmax), len(depth), overlays, f"heightmap, 0 .. {vmax:.3f} m")
        + _map(_png(in_hand, "viridis", 0.0, vmax), len(in_hand), [], "in-hand image")
        + q_figure
    )
    section = (
        f'<section class="step" id="t{t}"><h2>step {t}{" (last state)" if last else ""}</h2>'
        f'<div class="row">{figures}{_table(facts)}</div></section>'
    )
    return section, agrees


def episode_page(root: str | Path, episode: int = 0, policy=None) -> str:
    """The HTML page of ``episode`` of the dataset at ``root`` (see the module docstring)."""
    from pixelds.data.cards.card import load_dataset_meta

    root = Path(root)
    info, meta = load_dataset_meta(root)
    task = meta.get("generation", {}).get("task", "?")
    space = meta.get("env_config", {})
    if policy is not None:
        if policy.task != task:
            raise PixeldsError(f"the policy was trained on {policy.task!r}, the dataset is {task!r}")
        problems = policy.network.config.action_space.differences(space)
        if problems:
            raise PixeldsError(f"the policy's action space differs from the dataset's: {', '.join(problems)}")
    f = read_episode(root, info, episode)
    n = len(f["tau_star"])
    vmax = max(0.05, float(f["observation.depth"].max()), float(f["observation.in_hand"].max()))
    sections, agree = [], []
    for t in range(n):
        section, agrees = _step(f, t, int(space["num_rotations"]), vmax, policy)
        sections.append(section)
        if agrees is not None:
            agree.append(agrees)
    seed = int(f["episode_seed"][0, 0])
    header = [
        ("dataset", str(root)),
        ("task", task),
        ("episode", f"{episode} (seed {seed})"),
        ("steps", f"{n - 1} actions, {'success' if f['next.success'][-1, 0] else 'no success'}"),
    ]
    if policy is not None:
        header.append(("policy", policy.source))
        if agree:
            header.append(
                ("agreement", f"greedy action = the expert's in {sum(agree)} of {len(agree)} states")
            )
    roles = [r for r in COLOURS if r != "policy" or policy is not None]
    legend = " ".join(f'<span style="color:{COLOURS[r]}">&#9473;</span> {r}' for r in roles)
    title = f"{task} episode {episode}"
    return PAGE.format(
        title=html.escape(title),
        head=_table(header),
        legend=legend + " (dashed: the expert's, where it differs from what was executed)",
        steps="\n".join(sections),
        meta=html.escape(json.dumps({"dataset": str(root), "episode": episode, "seed": seed})),
    )


def write_page(root: str | Path, out: str | Path, episode: int = 0, policy=None) -> Path:
    """Write :func:`episode_page` to ``out`` (atomically: a crash leaves no half-written page)."""
    from pixelds.atomic import atomic_path

    out = Path(out)
    if not out.parent.exists():
        raise PixeldsError(f"output folder {out.parent} does not exist")
    text = episode_page(root, episode, policy)
    with atomic_path(out) as tmp:
        Path(tmp).write_text(text)
    return out


PAGE = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>pixelds: {title}</title>
<meta name="pixelds-view" content="{meta}">
<style>
body {{ font: 14px/1.4 system-ui, sans-serif; margin: 24px; background: #111; color: #eee; }}
h1 {{ font-size: 20px; margin: 0 0 8px; }} h2 {{ font-size: 15px; margin: 0 0 6px; }}
table {{ border-collapse: collapse; }} th {{ text-align: left; padding: 2px 12px 2px 0; color: #aaa;
  font-weight: normal; vertical-align: top; }} td {{ padding: 2px 0; }}
.step {{ border-top: 1px solid #333; padding: 12px 0; }} .row {{ display: flex; gap: 16px;
  align-items: flex-start; flex-wrap: wrap; }}
figure {{ margin: 0; }} figcaption {{ color: #aaa; font-size: 12px; margin-top: 4px; }}
.map {{ position: relative; }} .map img, .map svg {{ position: absolute; inset: 0; width: 100%;
  height: 100%; }} .map img {{ image-rendering: pixelated; }}
.legend {{ color: #aaa; margin: 8px 0 4px; }}
</style></head>
<body><h1>pixelds: {title}</h1>{head}
<p class="legend">{legend}</p>
{steps}
</body></html>
"""
