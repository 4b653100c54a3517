"""Export a pixelds dataset to one HDF5 file in the robomimic layout.

robomimic (and the many learners that copied its loader) read demonstrations from::

    data                      attrs: total (transitions over all demos), env_args (JSON string)
      demo_<i>                attrs: num_samples (T), seed, success, terminal, episode_index
        obs/depth             (T, H, W)   float32  heightmap I_t, metres (0.1 mm grid)
        obs/in_hand           (T, h, h)   float32  in-hand crop H_{t-1}
        obs/holding           (T, 1)      float32  c_t
        next_obs/...          same keys, the state after each action (frames 1..T)
        actions               (T, 3)      float32  executed (row, col, rot), as robomimic expects
        actions_int           (T, 3)      int64    the same, exact integers for pixel-wise learners
        action_expert         (T, 3)      int64    the expert's action in each state
        rewards               (T,)        float32
        dones                 (T,)        int64    1 on the last transition
        tau_star, next_tau_star (T,)      int64    optimal steps-to-go before / after each action
        is_expert             (T,)        bool     the executed action is the expert's
    mask/train, mask/valid    demo names (``S`` bytes), the dataset's seed split

``i`` is the LeRobot ``episode_index``; a pixelds episode of ``T + 1`` frames is ``T`` transitions
(the ``is_last`` frame only appears as ``next_obs`` of the last one, so truncated episodes keep their
final state). ``actions`` is float32 because robomimic normalises and regresses float actions; the
values are small integers, exact in float32, and ``actions_int`` keeps the dtype the pixel-wise
policies index with. ``obs/depth`` is channel-less (T, H, W), as pixelds holds it (the dataset
stores (H, W, 1) depth-map images); robomimic's "depth" image modality wants (T, H, W, 1), so add the
axis in its config.
``env_args["type"]`` is the string "pixelds", not one of robomimic's EnvType integers: the episodes
are replayed with ``pixelds.make(env_name, **env_kwargs)``, not through robomimic's env wrappers.

The file is written under a temporary name next to ``out`` and renamed when complete, so a crash or a
kill never leaves a half-written file under the final name. Before writing, the dataset's format is
checked (:func:`pixelds.data.spec.check_format`), then its structure, schema and counts, and every
episode's content digest is compared with ``pixelds.json`` while it is converted: what lands in the
HDF5 file is exactly what was generated.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pixelds.data.features import episode_digest
from pixelds.data.layout import DatasetPaths, read_json
from pixelds.data.reading import iter_episode_frames, schema_shapes
from pixelds.data.spec import check_format
from pixelds.data.validation import validate
from pixelds.errors import PixeldsError

HDF5_FORMAT = "pixelds-hdf5/1"
GZIP_LEVEL = 4
OBS_KEYS = {"depth": "observation.depth", "in_hand": "observation.in_hand", "holding": "observation.state"}
BIG_OBS = ("depth", "in_hand")  # gzip-compressed; the rest is too small to gain from it
PRECHECKS = ("structure", "schema", "counts")


@dataclass
class ExportResult:
    """What :func:`export_hdf5` wrote, for the CLI's one-line summary."""

    out: Path
    demos: int
    total: int  # transitions (sum of num_samples)
    bytes: int
    wall_s: float


def _env_args(meta: dict) -> dict:
    """robomimic's ``env_args``: how to rebuild the environment, plus the pixelds provenance."""
    gen = meta.get("generation", {})
    return {
        "env_name": gen.get("task"),
        "type": "pixelds",
        "env_kwargs": meta.get("env_config", {}),
        "pixelds": {
            "format": meta.get("format"),
            "pixelds_version": meta.get("pixelds_version"),
            "lerobot_version": meta.get("lerobot_version"),
            "generation": gen,
            "task_description": meta.get("task_description"),
            "command": meta.get("command"),
            "seeds": {k: meta.get("seeds", {}).get(k) for k in ("start", "stop", "kept")},
            "seed_ranges": meta.get("seed_ranges"),
            "split_rule": {k: v for k, v in meta.get("split", {}).items() if not k.endswith("_episodes")},
            "expert": meta.get("expert"),
            "digest": meta.get("digest", {}).get("value"),
        },
    }


def _write_demo(group, frames: dict[str, np.ndarray], episode: int, seed: int) -> int:
    """Write one episode's ``T`` transitions into ``group``; returns ``T``."""
    t = len(frames["tau_star"]) - 1

    def put(name: str, data: np.ndarray, big: bool = False) -> None:
        kwargs = {"compression": "gzip", "compression_opts": GZIP_LEVEL, "shuffle": True} if big and t else {}
        group.create_dataset(name, data=np.ascontiguousarray(data), **kwargs)

    for key, feature in OBS_KEYS.items():
        put(f"obs/{key}", frames[feature][:t], key in BIG_OBS)
        put(f"next_obs/{key}", frames[feature][1:], key in BIG_OBS)
    actions = frames["action"][:t]
    put("actions", actions.astype(np.float32))
    put("actions_int", actions)
    put("action_expert", frames["action_expert"][:t])
    put("rewards", frames["next.reward"][:t, 0])
    put("dones", frames["next.done"][:t, 0].astype(np.int64))
    put("tau_star", frames["tau_star"][:t, 0])
    put("next_tau_star", frames["tau_star"][1:, 0])
    put("is_expert", frames["is_expert"][:t, 0])
    group.attrs["num_samples"] = t
    group.attrs["episode_index"] = episode
    group.attrs["seed"] = seed
    group.attrs["success"] = bool(frames["next.success"][-1, 0])
    group.attrs["terminal"] = bool(frames["is_terminal"][-1, 0])
    return t


def _names(episodes: list[int]) -> np.ndarray:
    return np.array([f"demo_{i}".encode() for i in episodes], dtype="S")


def _check_source(root: Path) -> dict:
    """pixelds.json of a dataset fit for export; PixeldsError saying why not otherwise."""
    paths = DatasetPaths(root)
    if not root.exists():
        raise PixeldsError(f"{root} does not exist")
    if not root.is_dir():
        raise PixeldsError(f"{root} is not a folder")
    if not paths.info.is_file():
        raise PixeldsError(f"{root} is not a LeRobot dataset (no meta/info.json)")
    if not paths.pixelds_meta.is_file():
        raise PixeldsError(f"{root} is not a pixelds dataset (no meta/pixelds.json)")
    try:
        meta = read_json(paths.pixelds_meta)
    except (OSError, ValueError):
        meta = None  # the structure check below says what is wrong with it
    if isinstance(meta, dict):
        check_format(meta, root)  # in its own line, rather than inside the structure check's
    report = validate(root, only=PRECHECKS)
    if not report.ok:
        bad = next(c for c in report.checks if not c.ok)
        raise PixeldsError(f"{root} fails the {bad.name} check ({bad.message}); see pixelds validate {root}")
    return read_json(paths.pixelds_meta)


def export_hdf5(root: str | Path, out: str | Path, *, force: bool = False) -> ExportResult:
    """Write the dataset at ``root`` to ``out`` (robomimic layout); see the module docstring.

    Refuses to replace an existing ``out`` unless ``force``. Raises PixeldsError for a folder that is
    not a sound pixelds dataset and for content that does not match its recorded digests.
    """
    import h5py

    t0 = time.perf_counter()
    root, out = Path(root), Path(out)
    if out.is_dir():
        raise PixeldsError(f"{out} is a folder; give the path of the .hdf5 file to write")
    if out.exists() and not force:
        raise PixeldsError(f"{out} already exists; pass --force to replace it")
    meta = _check_source(root)
    cfg = meta["env_config"]
    shapes = schema_shapes(int(cfg["pixels"]), int(cfg["in_hand_size"]))
    kept = meta["seeds"]["kept"]
    digests = meta["digest"]["episodes"]
    files = sorted(DatasetPaths(root).data.glob("chunk-*/file-*.parquet"))

    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp-{os.getpid()}")
    total = demos = 0
    try:
        with h5py.File(tmp, "w") as f:
            f.attrs["format"] = HDF5_FORMAT
            data = f.create_group("data")
            for ep, frames in iter_episode_frames(files, shapes):
                if episode_digest(frames) != digests[ep]:
                    raise PixeldsError(
                        f"episode {ep} of {root} does not match its digest in pixelds.json; "
                        f"see pixelds validate {root}"
                    )
                total += _write_demo(data.create_group(f"demo_{ep}"), frames, ep, int(kept[ep]))
                demos += 1
            data.attrs["total"] = total
            data.attrs["env_args"] = json.dumps(_env_args(meta))
            mask = f.create_group("mask")
            mask.create_dataset("train", data=_names(meta["split"]["train_episodes"]))
            mask.create_dataset("valid", data=_names(meta["split"]["valid_episodes"]))
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)
    return ExportResult(
        out=out, demos=demos, total=total, bytes=out.stat().st_size, wall_s=time.perf_counter() - t0
    )


__all__ = ["ExportResult", "export_hdf5"]
