"""The checks of :func:`pixelds.data.validation.validate` that read the metadata and the file layout.

``structure``, ``schema``, ``counts`` and ``loadability`` (see :mod:`pixelds.data.validation`) establish
that the folder is a complete LeRobot v3.0 dataset described by its ``pixelds.json``. ``counts`` also
reads every small column of every data file into the shared context, so the frame checks of
:mod:`pixelds.data.validation.frames` run on arrays already in memory.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from pixelds.data.features import DEPTH_MAPS, lerobot_features, stored_name
from pixelds.data.reading import BIG_FEATURE, LEROBOT_COLUMNS, column_to_numpy, read_episode, schema_shapes
from pixelds.data.spec import format_error
from pixelds.data.validation.report import (
    Check,
    _Context,
    _examples,
    _field,
    _int_list,
    _is_int,
    _Problems,
    _skip,
    _str_list,
    _typed_list,
)


def _read_json(path: Path) -> tuple[Any, str | None]:
    try:
        with open(path) as f:
            return json.load(f), None
    except FileNotFoundError:
        return None, f"{path.name} is missing"
    except (OSError, UnicodeDecodeError) as exc:
        return None, f"{path.name} cannot be read: {exc}"
    except json.JSONDecodeError as exc:
        return None, f"{path.name} is not valid JSON ({exc})"


def _rel(ctx: _Context, path: Path) -> str:
    try:
        return str(path.relative_to(ctx.paths.root))
    except ValueError:
        return str(path)


# pixelds.json entries the checks rely on, with what they must hold
_META_FIELDS: dict[tuple[str, ...], tuple[Callable[[Any], bool], str]] = {
    ("generation",): (lambda v: isinstance(v, dict), "an object"),
    ("env_config",): (lambda v: isinstance(v, dict), "an object"),
    ("counts", "episodes"): (_is_int, "an integer"),
    ("counts", "frames"): (_is_int, "an integer"),
    ("seeds", "kept"): (_int_list, "a list of integers"),
    ("split", "valid_modulus"): (_is_int, "an integer"),
    ("split", "valid_remainder"): (_is_int, "an integer"),
    ("split", "train_episodes"): (_int_list, "a list of integers"),
    ("split", "valid_episodes"): (_int_list, "a list of integers"),
    ("digest", "value"): (lambda v: isinstance(v, str), "a string"),
    ("digest", "episodes"): (_str_list, "a list of strings"),
}


# ----------------------------------------------------------------------------- checks
def _check_structure(ctx: _Context) -> Check:
    p = _Problems()
    root = ctx.paths.root
    if not root.is_dir():
        return Check(
            "structure", False, f"{root} is not a folder" if root.exists() else f"{root} does not exist"
        )
    info, err = _read_json(ctx.paths.info)
    if err:
        p.add(f"meta/{err}")
    elif not isinstance(info, dict):
        p.add("meta/info.json does not hold a JSON object")
    else:
        ctx.info = info
        version = info.get("codebase_version")
        if version != "v3.0":
            p.add(f"meta/info.json: codebase_version is {version!r}, want 'v3.0'")
        if not isinstance(info.get("features"), dict):
            p.add("meta/info.json has no 'features' object")
    meta, err = _read_json(ctx.paths.pixelds_meta)
    if err and not ctx.paths.pixelds_meta.exists():
        p.add(f"meta/{err} (not a pixelds dataset, or its metadata was lost)")
    elif err:
        p.add(f"meta/{err}")
    elif not isinstance(meta, dict):
        p.add("meta/pixelds.json does not hold a JSON object")
    elif (refused := format_error(meta, root)) is not None:
        # Nothing else about a dataset of another format is checked: its features, and maybe its
        # metadata, are not what this pixelds describes, so every other finding would only repeat this.
        p.add(refused)
    else:
        ctx.meta = meta
        for keys, (valid, what) in _META_FIELDS.items():
            if not valid(_field(meta, *keys)):
                p.add(f"meta/pixelds.json: {'.'.join(keys)} is missing or not {what}")
    if not (ctx.paths.meta / "tasks.parquet").is_file():
        p.add("meta/tasks.parquet is missing")
    if not sorted(ctx.paths.meta.glob("episodes/chunk-*/file-*.parquet")):
        p.add("meta/episodes/ holds no parquet file")
    if ctx.paths.swap_journal.exists():
        p.add("interrupted merge (.pixelds/swap.json is pending): run pixelds generate --resume")
    ctx.structure_ok = not p
    version = ctx.info.get("codebase_version") if ctx.info else None
    return p.check("structure", f"LeRobot {version} dataset with pixelds metadata, no pending merge")


def _check_schema(ctx: _Context) -> Check:
    if ctx.meta is None:
        return _skip("schema", "meta/pixelds.json is unreadable or of another format (see structure)")
    from pixelds.env.config import EnvConfig

    env = _field(ctx.meta, "env_config")
    try:
        if not isinstance(env, dict):
            raise ValueError("missing")
        cfg = EnvConfig.from_kwargs(**env)
    except (TypeError, ValueError) as exc:
        return Check("schema", False, f"pixelds.json env_config is not a valid env config: {exc}")
    ctx.shapes = schema_shapes(cfg.pixels, cfg.in_hand_size)
    if ctx.info is None or not isinstance(ctx.info.get("features"), dict):
        return _skip("schema", "meta/info.json features could not be read (see structure)")
    p = _Problems()
    stored = ctx.info["features"]
    # JSON round trip: tuples become lists, as in info.json
    expected = json.loads(json.dumps(lerobot_features(cfg.pixels, cfg.in_hand_size)))
    pictures = set(DEPTH_MAPS.values())
    for name in [n for n in stored if "image" in n.lower() and n not in pictures]:
        p.add(f"feature {name!r} contains 'image' (lerobot would treat it as a picture)")
    for name, spec in expected.items():
        if name not in stored:
            p.add(f"feature {name!r} is missing from info.json")
            continue
        got = stored[name]
        for key in ("dtype", "shape", "names"):
            if not isinstance(got, dict) or got.get(key) != spec[key]:
                have = got.get(key) if isinstance(got, dict) else got
                p.add(f"feature {name!r}: {key} is {have!r}, want {spec[key]!r}")
        if "info" in spec and isinstance(got, dict):
            info = got.get("info") if isinstance(got.get("info"), dict) else {}
            for key, want in spec["info"].items():
                if info.get(key) != want:
                    p.add(f"feature {name!r}: info.{key} is {info.get(key)!r}, want {want!r}")
    for name in stored:
        if name not in expected and name not in LEROBOT_COLUMNS:
            p.add(f"unexpected feature {name!r} in info.json")
    for name in LEROBOT_COLUMNS:
        if name not in stored:
            p.add(f"lerobot column {name!r} is missing from info.json features")
    return p.check(
        "schema",
        f"{len(expected)} features match the schema for pixels={cfg.pixels}, in_hand={cfg.in_hand_size}; "
        "pictures stored as depth-map images",
    )


def _episodes_table(ctx: _Context, p: _Problems):
    import pyarrow as pa
    import pyarrow.parquet as pq

    cols = ["episode_index", "length", "dataset_from_index", "dataset_to_index"]
    cols += ["data/chunk_index", "data/file_index"]
    tables = []
    for path in sorted(ctx.paths.meta.glob("episodes/chunk-*/file-*.parquet")):
        try:
            tables.append(pq.read_table(path, columns=cols))
        except Exception as exc:  # any damage is a finding
            p.add(f"cannot read {_rel(ctx, path)}: {type(exc).__name__}: {exc}")
            return None
    if not tables:
        p.add("meta/episodes/ holds no parquet file")
        return None
    try:
        table = pa.concat_tables(tables)
    except Exception as exc:
        p.add(f"episodes metadata files do not share one schema: {exc}")
        return None
    return {c: table.column(c).to_numpy() for c in cols}


def _read_small_columns(ctx: _Context, p: _Problems) -> None:
    """Read every non-heightmap column of every data file into ``ctx.small`` (storage order)."""
    import pyarrow.parquet as pq

    assert ctx.shapes is not None
    small = {n: s for n, s in ctx.shapes.items() if int(np.prod(s[1])) <= BIG_FEATURE}
    parts: dict[str, list[np.ndarray]] = {n: [] for n in [*small, "episode_index", "frame_index", "index"]}
    for path in ctx.data_files:
        try:
            table = pq.ParquetFile(path).read(columns=list(parts))
        except Exception as exc:  # a truncated or corrupt file is a finding
            ctx.data_error = f"cannot read {_rel(ctx, path)}: {type(exc).__name__}: {exc}"
            p.add(ctx.data_error)
            return
        try:
            for n, (dtype, shape) in small.items():
                parts[n].append(column_to_numpy(table.column(n), dtype, shape))
            for n in ("episode_index", "frame_index", "index"):
                parts[n].append(column_to_numpy(table.column(n), "int64", (1,))[:, 0])
        except ValueError as exc:
            ctx.data_error = f"{_rel(ctx, path)}: column {n!r}: {exc}"
            p.add(ctx.data_error)
            return
    ctx.small = {n: np.concatenate(v) for n, v in parts.items()}
    _layout(ctx)


def _layout(ctx: _Context) -> None:
    """Group rows by episode (stable), for the vectorised per-episode checks."""
    assert ctx.small is not None
    ep = ctx.small["episode_index"]
    order = np.argsort(ep, kind="stable")
    sorted_ep = ep[order]
    episodes, starts, lengths = np.unique(sorted_ep, return_index=True, return_counts=True)
    ctx.order, ctx.episodes, ctx.starts, ctx.lengths = order, episodes, starts, lengths
    runs = 1 + int(np.count_nonzero(ep[1:] != ep[:-1])) if len(ep) else 0
    ctx.grouped = runs == len(episodes)


def _check_counts(ctx: _Context) -> Check:
    if ctx.info is None or ctx.meta is None:
        return _skip("counts", "info.json or pixelds.json is unreadable or of another format (see structure)")
    if ctx.shapes is None:
        return _skip("counts", "no usable env config to decode the data with (see schema)")
    p = _Problems()
    info, meta = ctx.info, ctx.meta
    ctx.data_files = sorted(ctx.paths.data.glob("chunk-*/file-*.parquet"))
    if not ctx.data_files:
        ctx.data_error = "no data files under data/"
        p.add("no data files under data/ (data/chunk-*/file-*.parquet)")
    episodes_meta = _episodes_table(ctx, p)
    if episodes_meta is not None:
        data_path = info.get("data_path", "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet")
        refs = sorted(
            set(zip(episodes_meta["data/chunk_index"], episodes_meta["data/file_index"], strict=True))
        )
        referenced: set[str] | None = set()
        for chunk, file in refs:
            try:
                rel = str(data_path).format(chunk_index=int(chunk), file_index=int(file))
            except (KeyError, IndexError, ValueError) as exc:
                p.add(f"info.json data_path {data_path!r} is not a valid template ({exc!r})")
                referenced = None
                break
            referenced.add(rel)
            if not (ctx.paths.root / rel).is_file():
                p.add(f"data file {rel} (referenced by the episodes metadata) is missing")
        for path in ctx.data_files if referenced is not None else []:
            if _rel(ctx, path) not in referenced:
                p.add(f"data file {_rel(ctx, path)} is not referenced by the episodes metadata")
    if ctx.data_files:
        _read_small_columns(ctx, p)

    declared = {
        "info.json total_episodes": info.get("total_episodes"),
        "pixelds.json counts.episodes": _field(meta, "counts", "episodes"),
        "pixelds.json seeds.kept": len(_typed_list(meta, "seeds", "kept") or []),
        "pixelds.json digest.episodes": len(_typed_list(meta, "digest", "episodes", valid=_str_list) or []),
    }
    declared_frames = {
        "info.json total_frames": info.get("total_frames"),
        "pixelds.json counts.frames": _field(meta, "counts", "frames"),
    }
    if episodes_meta is not None:
        declared["episodes metadata rows"] = len(episodes_meta["episode_index"])
        declared_frames["sum of episode lengths"] = int(episodes_meta["length"].sum())
    if ctx.small is not None:
        declared["episodes in data"] = len(ctx.episodes)
        declared_frames["rows in data"] = len(ctx.small["index"])
    for what, values in (("episodes", declared), ("frames", declared_frames)):
        if len({json.dumps(v) for v in values.values()}) > 1:
            p.add(f"{what} counts disagree: " + ", ".join(f"{k} {v}" for k, v in values.items()))
    if ctx.small is not None:
        eps, lengths = ctx.episodes, ctx.lengths
        n_rows = len(ctx.small["index"])
        if len(eps) and eps[0] < 0:
            p.add(f"negative episode_index values: {_examples(eps[eps < 0])}")
        elif len(eps) and not np.array_equal(eps, np.arange(len(eps))):
            missing = np.setdiff1d(np.arange(int(eps[-1]) + 1), eps)
            p.add(f"episode_index is not contiguous from 0: missing {_examples(missing)}")
        if not ctx.grouped:
            p.add("rows of some episodes are not contiguous in the data files")
        elif len(ctx.small["episode_index"]) and np.any(np.diff(ctx.small["episode_index"]) < 0):
            p.add("episodes are not stored in episode_index order")
        if not np.array_equal(ctx.small["index"], np.arange(n_rows)):
            p.add(f"index column is not 0..{n_rows - 1} in storage order")
        pos = np.arange(n_rows) - np.repeat(ctx.starts, lengths)
        bad = ctx.small["frame_index"][ctx.order] != pos
        if np.any(bad):
            bad_eps = np.unique(ctx.small["episode_index"][ctx.order][bad])
            p.add(f"frame_index is not 0..len-1 in {len(bad_eps)} episodes: {_examples(bad_eps)}")
        if episodes_meta is not None:
            by_meta = dict(
                zip(episodes_meta["episode_index"].tolist(), episodes_meta["length"].tolist(), strict=True)
            )
            wrong = [int(e) for e, n in zip(eps, lengths, strict=True) if by_meta.get(int(e)) != int(n)]
            if wrong:
                p.add(
                    f"{len(wrong)} episodes have another length than the episodes metadata says: "
                    f"{_examples(wrong)}"
                )
            starts_meta = episodes_meta["dataset_from_index"]
            ends_meta = episodes_meta["dataset_to_index"]
            if np.any(ends_meta - starts_meta != episodes_meta["length"]) or np.any(
                starts_meta[1:] != ends_meta[:-1]
            ):
                p.add("episodes metadata dataset_from_index/dataset_to_index are not consecutive ranges")
    ctx.counts_ok = not p
    n_ep = declared.get("episodes in data", declared["info.json total_episodes"])
    n_fr = declared_frames.get("rows in data", declared_frames["info.json total_frames"])
    return p.check(
        "counts", f"{n_ep} episodes, {n_fr} frames in {len(ctx.data_files)} data file(s); all counts agree"
    )


def _check_loadability(ctx: _Context, repo_id: str | None) -> Check:
    # A LeRobotDataset that finds files missing or short falls back to downloading from the Hub, so it
    # is only opened once the local files are known to be complete.
    if not (ctx.structure_ok and ctx.counts_ok):
        return _skip("loadability", "needs passing structure and counts checks")
    try:
        from pixelds.data.lerobot_compat import open_lerobot_dataset

        task = str(_field(ctx.meta, "generation", "task") or "dataset")
        ds = open_lerobot_dataset(repo_id or f"local/{task}", ctx.paths.root)
        n = len(ds)
        if n == 0:
            return Check("loadability", False, "LeRobotDataset opened but holds no frames")
        first, last = ds[0], ds[n - 1]
        shapes = ctx.shapes or {}
        for item, where in ((first, 0), (last, n - 1)):
            for name, (_, shape) in shapes.items():
                key = stored_name(name)
                if key not in item:
                    return Check("loadability", False, f"frame {where} from LeRobotDataset has no {key!r}")
                if key != name:  # a depth-map image comes as a (1, H, W) float32 tensor in metres
                    shape = (1, *shape)
                    if str(item[key].dtype) != "torch.float32":
                        return Check("loadability", False, f"frame {where}: {key!r} is {item[key].dtype}")
                got = tuple(item[key].shape)
                if got != shape and not (shape == (1,) and got == ()):
                    return Check(
                        "loadability", False, f"frame {where}: {key!r} has shape {got}, want {shape}"
                    )
                if key != name:  # and holds the stored metres, unscaled
                    ep, t = int(item["episode_index"]), int(item["frame_index"])
                    stored = read_episode(ctx.paths.root, ctx.info, ep, [name])[name][t]
                    if not np.array_equal(item[key].numpy()[0], stored):
                        return Check(
                            "loadability", False, f"frame {where}: {key!r} differs from the stored heights"
                        )
        if int(last["index"]) != n - 1 or int(first["index"]) != 0:
            return Check("loadability", False, "first/last frame index is not 0 / len-1")
    except Exception as exc:  # anything lerobot raises is the finding
        return Check("loadability", False, f"LeRobotDataset failed: {type(exc).__name__}: {exc}")
    return Check("loadability", True, f"LeRobotDataset loads {ds.num_episodes} episodes, {n} frames")
