"""The dataset card: ``DIR/README.md`` and ``DIR/preview.png``, rendered from ``datasets_cards/``.

A card is only worth publishing if it is true, so everything on it comes from the dataset itself:
counts and statistics are recomputed from the parquet files (and must agree with ``meta/pixelds.json``),
the command, seeds, split rule, expert success and digest are copied from ``meta/pixelds.json``, the
features table from :func:`pixelds.data.features.feature_table`, and the preview is drawn from the
first episode's stored frames.

The templates are filled by the strict renderer of :mod:`pixelds.data.cards.templates` (a placeholder
without a value is an error) and the preview is drawn by :mod:`pixelds.data.cards.preview`; both are
re-exported here.

The card ends with a hidden marker (digest, repo id, license) so that ``pixelds push`` can tell a card
that still describes the dataset from one left over from before the dataset was extended.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pixelds.atomic import write_text_atomic
from pixelds.data.cards.preview import render_preview
from pixelds.data.cards.templates import (
    TEMPLATES_DIR,
    TemplateError,
    expand_includes,
    fill_placeholders,
    render_template,
)
from pixelds.data.features import FPS, HELD_AS, feature_table, stored_name
from pixelds.data.layout import DatasetPaths, parquet_files, read_json, writer_lock
from pixelds.data.spec import check_format
from pixelds.errors import PixeldsError

DEFAULT_LICENSE = "mit"
CARD_NAME = "README.md"
PREVIEW_NAME = "preview.png"
MARKER_RE = re.compile(r"<!-- pixelds-card: (\{.*?\}) -->")

# LeRobot's own columns, which feature_table does not describe.
_LEROBOT_COLUMNS = {
    "timestamp": "seconds since the episode start (frame_index / fps)",
    "frame_index": "index of the frame in its episode (0 .. T)",
    "episode_index": "index of the episode in the dataset",
    "index": "index of the frame in the dataset",
    "task_index": "index into meta/tasks.parquet (the task description)",
}
_TASK_TITLES = {
    "block_stacking": "Block Stacking",
    "house_building_1": "House Building 1",
    "house_building_2": "House Building 2",
    "house_building_3": "House Building 3",
    "house_building_4": "House Building 4",
}
_KIND_NAMES = {"cube": "cube", "brick": "brick", "triangle": "short triangular roof", "roof": "long roof"}


# ----------------------------------------------------------------------------- reading the dataset
def load_dataset_meta(root: str | Path) -> tuple[dict, dict]:
    """``(info.json, pixelds.json)`` of the dataset at ``root``; PixeldsError when it is not usable,
    also for a dataset in a format this pixelds does not read (:func:`pixelds.data.spec.check_format`).

    A pending swap journal means a merge was interrupted half-way: ``data/`` and ``meta/`` may be from
    different states, so nothing about the folder can be trusted until ``generate --resume`` ends it.
    """
    paths = DatasetPaths(Path(root))
    if not paths.root.is_dir():
        raise PixeldsError(f"{paths.root} is not a folder")
    if paths.swap_journal.is_file():
        raise PixeldsError(
            f"{paths.root} has an interrupted merge ({paths.swap_journal}); "
            f"run `pixelds generate --resume --out {paths.root} ...` to finish it first"
        )
    for f in (paths.info, paths.pixelds_meta):
        if not f.is_file():
            raise PixeldsError(
                f"{paths.root} is not a pixelds dataset: {f.relative_to(paths.root)} is missing"
            )
    try:
        info, meta = read_json(paths.info), read_json(paths.pixelds_meta)
    except json.JSONDecodeError as exc:
        raise PixeldsError(f"{paths.root}: unreadable metadata ({exc})") from exc
    check_format(meta, paths.root)
    return info, meta


def _folder_bytes(folder: Path) -> int:
    return sum(p.stat().st_size for p in folder.rglob("*") if p.is_file()) if folder.is_dir() else 0


@dataclass(frozen=True)
class DatasetStats:
    """Numbers on the card, recomputed from the files (not copied from pixelds.json)."""

    episodes: int
    frames: int
    lengths: tuple[int, ...]  # actions per episode (frames - 1)
    tau_at_reset: tuple[int, ...]
    final_success: tuple[bool, ...]
    data_bytes: int
    meta_bytes: int

    @property
    def actions(self) -> int:
        return sum(self.lengths)


def compute_stats(root: str | Path, info: dict, meta: dict) -> DatasetStats:
    """Recompute the card's numbers from ``data/`` and ``meta/episodes/``; PixeldsError when they
    disagree with ``info.json`` or ``pixelds.json`` (a card must not describe a broken dataset)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    paths = DatasetPaths(Path(root))
    ep_files = parquet_files(paths.meta / "episodes")
    data_files = parquet_files(paths.data)
    if not ep_files or not data_files:
        raise PixeldsError(f"{paths.root}: no episode or data parquet files")
    eps = pa.concat_tables(pq.read_table(f, columns=["episode_index", "length"]) for f in ep_files)
    order = np.argsort(eps.column("episode_index").to_numpy())
    frame_counts = eps.column("length").to_numpy()[order]
    cols = ["episode_index", "frame_index", "tau_star", "is_last", "next.success"]
    data = pa.concat_tables(pq.read_table(f, columns=cols) for f in data_files)
    ep_idx = data.column("episode_index").to_numpy()
    frame_idx = data.column("frame_index").to_numpy()
    tau = data.column("tau_star").to_numpy()
    last = data.column("is_last").to_numpy(zero_copy_only=False)
    success = data.column("next.success").to_numpy(zero_copy_only=False)
    n_ep = len(frame_counts)
    first = frame_idx == 0
    tau0 = np.full(n_ep, -1, dtype=np.int64)
    tau0[ep_idx[first]] = tau[first]
    final = np.zeros(n_ep, dtype=bool)
    final[ep_idx[last]] = success[last]
    counts = meta["counts"]
    problems = []
    if n_ep != counts["episodes"] or n_ep != info.get("total_episodes"):
        problems.append(
            f"{n_ep} episodes in meta/episodes, {counts['episodes']} in pixelds.json, "
            f"{info.get('total_episodes')} in info.json"
        )
    if len(data) != counts["frames"] or len(data) != info.get("total_frames"):
        problems.append(
            f"{len(data)} frames in data/, {counts['frames']} in pixelds.json, "
            f"{info.get('total_frames')} in info.json"
        )
    if int(frame_counts.sum()) != len(data) or int(first.sum()) != n_ep or int(last.sum()) != n_ep:
        problems.append("episode lengths in meta/episodes do not match the frames in data/")
    if problems:
        raise PixeldsError(f"{paths.root} is inconsistent: {'; '.join(problems)}")
    return DatasetStats(
        episodes=n_ep,
        frames=len(data),
        lengths=tuple(int(n) - 1 for n in frame_counts),
        tau_at_reset=tuple(int(t) for t in tau0),
        final_success=tuple(bool(s) for s in final),
        data_bytes=_folder_bytes(paths.data),
        meta_bytes=_folder_bytes(paths.meta),
    )


# ----------------------------------------------------------------------------- values
def _bytes(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if abs(n) < 1024 or unit == "TiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    raise AssertionError("unreachable")


def _cell(text: object) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _size_category(n: int) -> str:
    """Hugging Face's ``size_categories`` bucket for ``n`` rows."""
    if n < 1000:
        return "n<1K"
    bounds = ["1K", "10K", "100K", "1M", "10M", "100M", "1B", "10B", "100B", "1T"]
    exp = int(math.log10(n))
    return f"{bounds[exp - 3]}<n<{bounds[exp - 2]}" if exp < 12 else "n>1T"


def _cli_value(v: object) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    return "null" if v is None else str(v)


def equivalent_command(meta: dict) -> str:
    """A ``pixelds generate`` command that makes this dataset (for datasets made through the API)."""
    import shlex

    g = meta["generation"]
    parts = ["pixelds", "generate", "--task", g["task"], "--episodes", str(meta["counts"]["episodes"])]
    parts += ["--seed-start", str(g.get("seed_start", 0))]
    if g.get("keep_failures"):
        parts.append("--keep-failures")
    if g.get("env"):
        parts += ["--config", *(f"{k}={_cli_value(v)}" for k, v in sorted(g["env"].items()))]
    return " ".join(shlex.quote(p) for p in parts)


def _role_text(role) -> str:
    kind = _KIND_NAMES.get(str(role.kind), str(role.kind))
    if role.on is None:
        where = "on the table"
    elif isinstance(role.on, str):
        where = f"on `{role.on}`"
    else:
        where = "resting on both " + " and ".join(f"`{s}`" for s in role.on)
    beside = f", beside `{role.beside}`" if role.beside else ""
    return f"`{role.name}` ({kind}) {where}{beside}"


def task_values(task: str, env: Mapping[str, object]) -> dict[str, str]:
    """The task-specific values the ``<task>.md`` templates use (from the task catalog)."""
    from pixelds.data.spec import GenerationSpec

    spec = GenerationSpec(task=task, env=dict(env)).task_spec()
    kinds = Counter(str(k) for k in spec.objects)
    objects = ", ".join(f"{n} {_KIND_NAMES.get(k, k)}{'s' if n > 1 else ''}" for k, n in kinds.items())
    max_steps = env.get("max_steps") or spec.max_steps
    title = _TASK_TITLES.get(task, task)
    if task == "block_stacking":
        title += f", {kinds['cube']} cubes"
    yaw = env.get("random_yaw", True)
    return {
        "task": task,
        "task_title": title,
        "title": f"pixelds: {title}",
        "pretty_name": json.dumps(f"pixelds {title}: expert pick/place demonstrations"),
        "task_description": spec.description,
        "env_id": spec.env_id,
        "objects": objects,
        "num_objects": str(len(spec.objects)),
        "num_cubes": str(kinds["cube"]),
        "optimal_steps": str(spec.optimal_steps),
        "max_steps": str(max_steps),
        "goal_list": "\n".join(f"{i}. {_role_text(r)}" for i, r in enumerate(spec.goal, 1)),
        "placement": "at random positions and yaws" if yaw else "at random positions, all axis-aligned",
    }


def card_values(
    root: str | Path, repo_id: str | None = None, license: str = DEFAULT_LICENSE
) -> dict[str, str]:
    """Every value a card template may use, for the dataset at ``root``."""
    info, meta = load_dataset_meta(root)
    stats = compute_stats(root, info, meta)
    return build_values(info, meta, stats, repo_id=repo_id, license=license)


def check_license(license: str) -> None:
    """ValueError unless ``license`` looks like a Hugging Face license id (lower case, e.g. 'mit')."""
    if not re.fullmatch(r"[a-z0-9][a-z0-9.\-]*", license):
        raise ValueError(
            f"--license must be a Hugging Face license id such as 'mit' or 'cc-by-4.0', got {license!r}"
        )


def _feature_rows(info: dict, env: dict) -> list[str]:
    """One table row per stored feature: name, dtype, shape and what it holds."""
    table = feature_table(env["pixels"], env["in_hand_size"])
    rows = []
    for name, spec in info["features"].items():
        dtype, shape = spec["dtype"], tuple(spec["shape"])
        held = HELD_AS.get(name, name)  # a stored depth-map image holds an in-memory array
        desc = table[held][3] if held in table else _LEROBOT_COLUMNS.get(name, "")
        if (spec.get("info") or {}).get("is_depth_map"):
            dtype, desc = "image (depth map)", f"{desc}; float32 TIFF, metres"
        rows.append(f"| `{name}` | {dtype} | {_cell(shape)} | {_cell(desc)} |")
    return rows


def _picture_values(pixels: int) -> dict[str, str]:
    """How the heightmaps are stored and read back."""
    return {
        "pictures_note": (
            "The heightmap and the in-hand crop are LeRobot depth-map images (`info.is_depth_map`, "
            "float32 TIFF in metres): lerobot-doctor finds image features, and lerobot-dataset-viz "
            "(lerobot 0.7.1) shows both per frame."
        ),
        "depth_key": stored_name("observation.depth"),
        "depth_unit_note": (
            '# lerobot 0.6+ returns depth maps in millimetres unless depth_output_unit="m";\n'
            "# lerobot 0.4.4 has no such argument (leave it out) and returns metres\n"
        ),
        "depth_unit_arg": ', depth_output_unit="m"',
        "depth_item_shape": f"1, {pixels}, {pixels}",
        "depth_pair_shape": f"2, 1, {pixels}, {pixels}",
    }


def _episode_values(stats: DatasetStats) -> dict[str, str]:
    """Counts, episode lengths, tau* at reset and sizes."""
    lengths = np.asarray(stats.lengths)
    tau0 = Counter(stats.tau_at_reset)
    tau_rows = [f"| {t} | {n} | {100 * n / stats.episodes:.0f}% |" for t, n in sorted(tau0.items())]
    optimal = sum(1 for n, t in zip(stats.lengths, stats.tau_at_reset, strict=True) if n == t)
    return {
        "size_category": _size_category(stats.frames),
        "episodes": f"{stats.episodes:,}",
        "frames": f"{stats.frames:,}",
        "actions": f"{stats.actions:,}",
        "final_successes": f"{sum(stats.final_success):,} / {stats.episodes:,}",
        "length_min": str(int(lengths.min())),
        "length_mean": f"{lengths.mean():.2f}",
        "length_max": str(int(lengths.max())),
        "tau_table": "\n".join(tau_rows),
        "tau_mean": f"{np.mean(stats.tau_at_reset):.2f}",
        "optimal_episodes": f"{optimal:,} / {stats.episodes:,}",
        "data_size": _bytes(stats.data_bytes),
        "meta_size": _bytes(stats.meta_bytes),
        "total_size": _bytes(stats.data_bytes + stats.meta_bytes),
        "data_bytes_per_frame": _bytes(stats.data_bytes / max(stats.frames, 1)),
        "bytes_per_frame": _bytes((stats.data_bytes + stats.meta_bytes) / max(stats.frames, 1)),
    }


def _provenance_values(meta: dict) -> dict[str, str]:
    """The command that made the dataset, the expert's record, seeds, split and digest."""
    command = meta.get("command") or ""
    if command:
        command_note = "This is the command recorded in `meta/pixelds.json` when the dataset was written."
    else:
        command = equivalent_command(meta)
        command_note = (
            "The dataset was written through the Python API, which records no command line; the "
            "command above makes the same dataset."
        )
    expert = meta["expert"]
    rate = expert.get("success_rate")
    seeds, ranges, split = meta["seeds"], meta["seed_ranges"], meta["split"]
    return {
        "command": command,
        "command_note": command_note,
        "expert_attempts": f"{expert['attempts']:,}",
        "expert_successes": f"{expert['successes']:,}",
        "expert_rate": "n/a" if rate is None else f"{100 * rate:.1f}%",
        "discarded": f"{len(seeds['discarded']):,}",
        "failed_kept": f"{len(seeds['failed_kept']):,}",
        "seed_start": str(seeds["start"]),
        "seed_stop": str(seeds["stop"]),
        "seeds_kept": f"{len(seeds['kept']):,}",
        "dataset_seed_start": f"{ranges['dataset'][0]:,}",
        "dataset_seed_stop": f"{ranges['dataset'][1]:,}",
        "eval_seed_start": f"{ranges['evaluation'][0]:,}",
        "eval_seed_stop": f"{ranges['evaluation'][1]:,}",
        "train_episodes": f"{len(split['train_episodes']):,}",
        "valid_episodes": f"{len(split['valid_episodes']):,}",
        "split_rule": split["rule"],
        "valid_modulus": str(split["valid_modulus"]),
        "valid_remainder": str(split["valid_remainder"]),
        "digest": meta["digest"]["value"],
        "digest_algorithm": meta["digest"]["algorithm"],
    }


def build_values(
    info: dict, meta: dict, stats: DatasetStats, repo_id: str | None = None, license: str = DEFAULT_LICENSE
) -> dict[str, str]:
    """The template values from already-loaded metadata and statistics (pure: no file access)."""
    check_license(license)
    gen, env = meta["generation"], meta["env_config"]
    task = gen["task"]
    values = task_values(task, gen.get("env", {}))
    values["task_description"] = meta.get("task_description") or values["task_description"]
    shown_repo = repo_id or f"YOUR_HF_USER/pixelds-{task}"
    repo_note = (
        f"On the Hub: [{repo_id}](https://huggingface.co/datasets/{repo_id})."
        if repo_id
        else f"Replace `{shown_repo}` below with the dataset's repo id (`pixelds push` renders the card "
        "again with it)."
    )
    kept = meta["seeds"]["kept"]
    frames_of_ep0 = stats.lengths[0] + 1 if stats.lengths else 0
    marker = {
        "digest": meta["digest"]["value"],
        "format": meta.get("format"),  # the digest names the content, not how it is stored
        "license": license,
        "repo_id": repo_id,
        "template": task,
    }
    values.update(_episode_values(stats))
    values.update(_picture_values(env["pixels"]))
    values.update(_provenance_values(meta))
    values.update(
        {
            "license": license,
            "pixels": str(env["pixels"]),
            "workspace_size": f"{env['workspace_size']:g}",
            "num_rotations": str(env["num_rotations"]),
            "codebase_version": str(info.get("codebase_version", "")),
            "lerobot_version": str(meta.get("lerobot_version", "unknown")),
            "pixelds_version": str(meta.get("pixelds_version", "unknown")),
            "fps": str(info.get("fps", FPS)),
            "frame_dt": f"{1 / info.get('fps', FPS):g}",
            "features_table": "\n".join(_feature_rows(info, env)),
            "env_table": "\n".join(f"| `{k}` | {_cli_value(v)} |" for k, v in sorted(env.items())),
            "repo_id": shown_repo,
            "repo_note": repo_note,
            "preview_alt": "heightmaps of episode 0 with the expert's actions drawn on them",
            "preview_caption": (
                f"Episode 0 (seed {kept[0] if kept else '?'}): the {frames_of_ep0} stored "
                "heightmaps, each with the action taken from it (red: pick, green: place; the bar is "
                "the gripper's jaw axis)."
            ),
            "card_marker": json.dumps(marker, sort_keys=True),
        }
    )
    return values


def render_card(
    root: str | Path,
    repo_id: str | None = None,
    license: str = DEFAULT_LICENSE,
    templates_dir: Path = TEMPLATES_DIR,
) -> str:
    """The card's Markdown for the dataset at ``root`` (``<task>.md`` of ``templates_dir``)."""
    import yaml
    from huggingface_hub import DatasetCard

    values = card_values(root, repo_id=repo_id, license=license)
    text = render_template(f"{values['task']}.md", values, templates_dir).rstrip("\n") + "\n"
    # Written in huggingface_hub's own serialisation of the front matter: the card lerobot uploads
    # from it (``DatasetCard(text)``) is then byte-identical to README.md, and bad YAML fails here.
    try:
        return str(DatasetCard(text))
    except (ValueError, TypeError, yaml.YAMLError) as exc:
        raise TemplateError(f"{values['task']}.md: invalid front matter ({exc})") from exc


def card_marker(text: str) -> dict | None:
    """The marker a rendered card carries (digest, repo_id, license, template), None if it has none."""
    m = MARKER_RE.search(text)
    if m is None:
        return None
    try:
        return json.loads(m.group(1))
    except json.JSONDecodeError:
        return None


# ----------------------------------------------------------------------------- writing
@dataclass(frozen=True)
class CardResult:
    readme: Path
    preview: Path
    text: str


def write_card_unlocked(
    root: str | Path,
    out: str | Path | None = None,
    repo_id: str | None = None,
    license: str = DEFAULT_LICENSE,
    templates_dir: Path = TEMPLATES_DIR,
) -> CardResult:
    """:func:`write_card` for a caller that already holds the dataset's lock (``pixelds push``)."""
    root = Path(root)
    readme = Path(out) if out is not None else root / CARD_NAME
    info, meta = load_dataset_meta(root)
    text = render_card(root, repo_id=repo_id, license=license, templates_dir=templates_dir)
    # The preview sits next to the card so that its relative link works wherever the card goes.
    preview = render_preview(root, readme.parent / PREVIEW_NAME, info, meta)
    write_text_atomic(readme, text)
    return CardResult(readme=readme, preview=preview, text=text)


def write_card(
    root: str | Path,
    out: str | Path | None = None,
    repo_id: str | None = None,
    license: str = DEFAULT_LICENSE,
    templates_dir: Path = TEMPLATES_DIR,
) -> CardResult:
    """Render ``README.md`` (default ``root/README.md``, else ``out``) and ``preview.png`` beside it.

    Holds the dataset's writer lock while reading, so a card is never computed from a dataset that a
    running ``pixelds generate`` is swapping. A read-only dataset (nothing can be writing it) is read
    without the lock.
    """
    paths = DatasetPaths(Path(root))
    load_dataset_meta(paths.root)  # a clear error before creating any lock file
    lock = writer_lock(paths) if os.access(paths.root, os.W_OK) else contextlib.nullcontext()
    with lock:
        return write_card_unlocked(paths.root, out, repo_id, license, templates_dir)


__all__ = [
    "CardResult",
    "DatasetStats",
    "TemplateError",
    "build_values",
    "card_marker",
    "card_values",
    "compute_stats",
    "equivalent_command",
    "expand_includes",
    "fill_placeholders",
    "load_dataset_meta",
    "render_card",
    "render_preview",
    "render_template",
    "task_values",
    "write_card",
    "write_card_unlocked",
]
