"""``pixelds validate``: check that a dataset folder is exactly what ``pixelds generate`` promises.

A dataset is used far from where it was made (copied, uploaded, extended, merged, exported), and the
ways it breaks are quiet: a truncated parquet file, an interrupted merge, an edited ``pixelds.json``,
a frame whose ``tau_star`` does not count down. :func:`validate` runs named checks, each reported as
pass/fail with a one-line reason, and never raises for a damaged dataset: what cannot be read is a
failing check, and a check that needs something an earlier one found broken is reported as skipped
(which also counts as not passing).

Checks, in order:

``structure``
    ``meta/info.json`` parses and says ``codebase_version`` v3.0, ``meta/pixelds.json`` parses, the
    LeRobot metadata files exist, and no merge swap (``.pixelds/swap.json``) is pending.
``schema``
    ``info.json`` features are :func:`~pixelds.data.features.lerobot_features` for the env config in
    ``pixelds.json`` (plus lerobot's own index columns), and no feature name contains "image".
``counts``
    episode/frame totals in ``info.json``, ``pixelds.json``, the episodes metadata and the rows in the
    data files agree; ``episode_index``, ``frame_index`` and ``index`` are contiguous.
``loadability``
    stock ``LeRobotDataset(repo_id, root=DIR)`` opens the folder and yields its first and last frame.
``frames``
    one ``is_last`` frame per episode, at its end; ``action`` is -1s exactly there; ``next.done`` on the
    last action; ``episode_seed`` constant and equal to ``seeds.kept[i]``; seeds unique, below the
    evaluation range.
``tau_star``
    ``tau_star >= -1``; it counts down by one to 0 on successful episodes; it is 0 exactly after a
    successful step.
``split``
    the train/valid episode lists in ``pixelds.json`` follow the seed rule and partition the episodes.
``digest``
    each episode's :func:`~pixelds.data.features.episode_digest`, recomputed from the stored frames,
    and the combined digest match ``pixelds.json``: the content is bit for bit what was generated.

Everything is read with pyarrow and checked with vectorised numpy, so a 10k-frame dataset takes a few
seconds (most of it the stock lerobot load); heightmaps are streamed in record batches, so memory stays
bounded for any dataset size.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pixelds.data.features import NO_ACTION, episode_digest, feature_table, lerobot_features
from pixelds.data.layout import DatasetPaths
from pixelds.data.seeds import EVAL_SEED_START, VALID_MODULUS, VALID_REMAINDER
from pixelds.data.spec import FORMAT, combined_digest

CHECKS: dict[str, str] = {
    "structure": "meta/info.json (v3.0) and meta/pixelds.json parse; no interrupted merge",
    "schema": "info.json features match the pixelds schema for the recorded env config",
    "counts": "episode and frame counts agree across info.json, pixelds.json, metadata and data",
    "loadability": "stock LeRobotDataset opens the folder and yields its first and last frame",
    "frames": "is_last, action, next.done and episode_seed follow the frame conventions",
    "tau_star": "tau_star >= -1, counts down to 0 on successful episodes, 0 exactly after success",
    "split": "train/valid episode lists follow the seed rule and partition the episodes",
    "digest": "episode and combined content digests match pixelds.json",
}

LEROBOT_COLUMNS = ("timestamp", "frame_index", "episode_index", "index", "task_index")
BIG_FEATURE = 16  # elements per frame above which a feature is only read by the streaming passes
BATCH_ROWS = 1024  # rows per record batch in the streaming passes (~33 MB of 90 x 90 heightmaps)
MAX_DETAILS = 8  # problems listed per check; the message always gives the full count


# ----------------------------------------------------------------------------- report
@dataclass
class Check:
    """One named check: ``ok`` is False for a failure and for a check that could not run."""

    name: str
    ok: bool
    message: str
    skipped: bool = False
    details: list[str] = field(default_factory=list)
    seconds: float = 0.0

    @property
    def status(self) -> str:
        """PASS, FAIL or SKIP (could not run because of an earlier finding)."""
        return "SKIP" if self.skipped else ("PASS" if self.ok else "FAIL")


@dataclass
class ValidationReport:
    """The result of :func:`validate`: every check, in order, and what the dataset holds."""

    root: Path
    checks: list[Check] = field(default_factory=list)
    episodes: int | None = None
    frames: int | None = None

    @property
    def ok(self) -> bool:
        return bool(self.checks) and all(c.ok for c in self.checks)

    @property
    def failed(self) -> list[Check]:
        return [c for c in self.checks if not c.ok and not c.skipped]

    @property
    def skipped(self) -> list[Check]:
        return [c for c in self.checks if c.skipped]

    def check(self, name: str) -> Check:
        for c in self.checks:
            if c.name == name:
                return c
        raise KeyError(name)

    def summary(self) -> str:
        n = len(self.checks)
        passed = sum(c.ok for c in self.checks)
        what = (
            f" ({self.episodes} episodes, {self.frames} frames)"
            if self.episodes is not None and self.frames is not None
            else ""
        )
        if self.ok:
            return f"OK: all {n} checks passed{what}"
        return (
            f"INVALID: {len(self.failed)} failed, {len(self.skipped)} skipped, {passed} of {n} passed{what}"
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "root": str(self.root),
            "ok": self.ok,
            "episodes": self.episodes,
            "frames": self.frames,
            "checks": [{**asdict(c), "status": c.status} for c in self.checks],
        }


class _Problems:
    """Collects problems of one check: a count per kind, and the first few examples."""

    def __init__(self) -> None:
        self.items: list[str] = []

    def add(self, text: str) -> None:
        self.items.append(text)

    def __bool__(self) -> bool:
        return bool(self.items)

    def check(self, name: str, ok_message: str) -> Check:
        if not self.items:
            return Check(name, True, ok_message)
        first = self.items[0]
        more = f" (+{len(self.items) - 1} more problems)" if len(self.items) > 1 else ""
        return Check(name, False, first + more, details=self.items[:MAX_DETAILS])


def _skip(name: str, reason: str) -> Check:
    return Check(name, False, f"skipped: {reason}", skipped=True)


def _examples(values: Iterable, limit: int = 5) -> str:
    values = [int(v) for v in values]
    text = ", ".join(str(v) for v in values[:limit])
    return text + (", ..." if len(values) > limit else "")


# ----------------------------------------------------------------------------- arrow -> numpy
def _arrow_value_type(dtype: str):
    import pyarrow as pa

    return {"float32": pa.float32(), "int64": pa.int64(), "bool": pa.bool_()}[dtype]


def column_to_numpy(column: Any, dtype: str, shape: tuple[int, ...]) -> np.ndarray:
    """A stored feature column as a ``(rows, *shape)`` array of ``dtype``; ValueError if it is not one.

    Scalar ``(1,)`` features are stored as plain columns, vectors as fixed-size lists and 2-D arrays as
    nested lists (``datasets``' Array2D extension type when ``datasets`` is imported). Every list level
    is checked against the schema's shape and the leaf type must be ``dtype`` exactly, so a digest
    computed from the result is over the very bytes that were generated.
    """
    import pyarrow as pa
    import pyarrow.compute as pc

    if isinstance(column, pa.ChunkedArray):
        if column.num_chunks == 1:
            column = column.chunk(0)
        else:  # one chunk per row group, and merged files hold one row group per episode
            chunks = column.chunks
            if chunks and isinstance(chunks[0], pa.ExtensionArray):
                chunks = [c.storage for c in chunks]
            if not chunks:
                return np.zeros((0, *shape), dtype=dtype)
            column = pa.concat_arrays(chunks)
    if isinstance(column, pa.ExtensionArray):
        column = column.storage
    rows = len(column)
    arr = column
    dims = list(shape)
    level = 0
    while (
        pa.types.is_list(arr.type)
        or pa.types.is_large_list(arr.type)
        or pa.types.is_fixed_size_list(arr.type)
    ):
        if arr.null_count:
            raise ValueError(f"{arr.null_count} null lists")
        if level >= len(dims):
            raise ValueError(f"stored with more nesting than the schema shape {tuple(shape)}")
        lengths = pc.list_value_length(arr).to_numpy(zero_copy_only=False)
        if len(lengths) and not np.all(lengths == dims[level]):
            raise ValueError(
                f"stored lists of length {int(lengths.min())}..{int(lengths.max())}, want {dims}"
            )
        arr = arr.flatten()
        level += 1
    if level != len(dims) and not (level == 0 and tuple(shape) == (1,)):
        raise ValueError(f"stored with {level} list levels, schema shape is {tuple(shape)}")
    want = _arrow_value_type(dtype)
    if arr.type != want:
        raise ValueError(f"stored as {arr.type}, schema says {dtype}")
    if arr.null_count:
        raise ValueError(f"{arr.null_count} null values")
    values = arr.to_numpy(zero_copy_only=False)
    if values.size != rows * int(np.prod(shape)):
        raise ValueError(f"{values.size} values for {rows} rows of shape {tuple(shape)}")
    return np.ascontiguousarray(values.astype(dtype, copy=False).reshape((rows, *shape)))


def schema_shapes(pixels: int, in_hand: int) -> dict[str, tuple[str, tuple[int, ...]]]:
    """Feature name -> (numpy dtype, per-frame shape), as in ``EpisodeRecord.frames``.

    Digests are over dtype, shape and bytes, so the stored columns must be rebuilt exactly like this.
    """
    return {name: (d, tuple(s)) for name, (d, s, _, _) in feature_table(pixels, in_hand).items()}


def iter_episode_frames(
    files: list[Path], shapes: dict[str, tuple[str, tuple[int, ...]]], batch_rows: int = BATCH_ROWS
) -> Iterator[tuple[int, dict[str, np.ndarray]]]:
    """Yield ``(episode_index, frames)`` for each run of rows of one episode, in storage order.

    ``frames`` maps every name in ``shapes`` to a ``(n, *shape)`` array, the way
    ``EpisodeRecord.frames`` holds them. Rows are read in record batches (an episode may span batches
    and files), so memory stays at a batch plus one episode. An episode whose rows are not contiguous
    comes out more than once; callers treat that as damage.
    """
    import pyarrow.parquet as pq

    names = list(shapes)
    carry: dict[str, list[np.ndarray]] | None = None
    carry_ep = -1

    def flush() -> tuple[int, dict[str, np.ndarray]]:
        assert carry is not None
        return carry_ep, {n: (p[0] if len(p) == 1 else np.concatenate(p)) for n, p in carry.items()}

    for path in files:
        pf = pq.ParquetFile(path)
        for batch in pf.iter_batches(batch_size=batch_rows, columns=[*names, "episode_index"]):
            if batch.num_rows == 0:
                continue
            ep = batch.column("episode_index").to_numpy(zero_copy_only=False)
            arrays = {}
            for n in names:
                try:
                    arrays[n] = column_to_numpy(batch.column(n), *shapes[n])
                except ValueError as exc:
                    raise ValueError(f"{path.name}: column {n!r}: {exc}") from exc
            starts = np.flatnonzero(np.r_[True, ep[1:] != ep[:-1]])
            ends = np.r_[starts[1:], len(ep)]
            for lo, hi in zip(starts.tolist(), ends.tolist(), strict=True):
                e = int(ep[lo])
                if carry is not None and e == carry_ep:
                    for n in names:
                        carry[n].append(arrays[n][lo:hi])
                    continue
                if carry is not None:
                    yield flush()
                carry, carry_ep = {n: [arrays[n][lo:hi]] for n in names}, e
    if carry is not None:
        yield flush()


# ----------------------------------------------------------------------------- context
@dataclass
class _Context:
    """What the checks learn about the dataset, for the checks after them."""

    paths: DatasetPaths
    info: dict | None = None
    meta: dict | None = None
    structure_ok: bool = False
    shapes: dict[str, tuple[str, tuple[int, ...]]] | None = None
    data_files: list[Path] = field(default_factory=list)
    small: dict[str, np.ndarray] | None = None  # small columns of all rows, storage order
    data_error: str | None = None
    counts_ok: bool = False
    grouped: bool = False  # every episode's rows are one contiguous run
    # per-row episode layout, for the vectorised frame checks (episode-sorted, stable)
    order: np.ndarray | None = None
    episodes: np.ndarray | None = None  # distinct episode_index values, ascending
    starts: np.ndarray | None = None  # first row (in `order`) of each episode
    lengths: np.ndarray | None = None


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


def _field(obj: Any, *keys: str) -> Any:
    """``obj[k1][k2]...``, or None where a level is missing or not an object (hand-edited JSON)."""
    for k in keys:
        if not isinstance(obj, dict):
            return None
        obj = obj.get(k)
    return obj


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _int_list(v: Any) -> bool:
    return isinstance(v, list) and all(map(_is_int, v))


def _str_list(v: Any) -> bool:
    return isinstance(v, list) and all(isinstance(d, str) for d in v)


def _typed_list(obj: Any, *keys: str, valid: Callable[[Any], bool] = _int_list) -> list | None:
    value = _field(obj, *keys)
    return value if valid(value) else None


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
    else:
        ctx.meta = meta
        if meta.get("format") != FORMAT:
            p.add(f"meta/pixelds.json: format is {meta.get('format')!r}, want {FORMAT!r}")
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
        return _skip("schema", "meta/pixelds.json could not be read (see structure)")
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
    for name in [n for n in stored if "image" in n.lower()]:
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
    for name in stored:
        if name not in expected and name not in LEROBOT_COLUMNS:
            p.add(f"unexpected feature {name!r} in info.json")
    for name in LEROBOT_COLUMNS:
        if name not in stored:
            p.add(f"lerobot column {name!r} is missing from info.json features")
    return p.check(
        "schema",
        f"{len(expected)} features match the schema for pixels={cfg.pixels}, in_hand={cfg.in_hand_size}",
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
        return _skip("counts", "info.json or pixelds.json could not be read (see structure)")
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
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        task = str(_field(ctx.meta, "generation", "task") or "dataset")
        ds = LeRobotDataset(repo_id or f"local/{task}", root=ctx.paths.root)
        n = len(ds)
        if n == 0:
            return Check("loadability", False, "LeRobotDataset opened but holds no frames")
        first, last = ds[0], ds[n - 1]
        shapes = ctx.shapes or {}
        for item, where in ((first, 0), (last, n - 1)):
            for name, (_, shape) in shapes.items():
                if name not in item:
                    return Check("loadability", False, f"frame {where} from LeRobotDataset has no {name!r}")
                got = tuple(item[name].shape)
                if got != shape and not (shape == (1,) and got == ()):
                    return Check(
                        "loadability", False, f"frame {where}: {name!r} has shape {got}, want {shape}"
                    )
        if int(last["index"]) != n - 1 or int(first["index"]) != 0:
            return Check("loadability", False, "first/last frame index is not 0 / len-1")
    except Exception as exc:  # anything lerobot raises is the finding
        return Check("loadability", False, f"LeRobotDataset failed: {type(exc).__name__}: {exc}")
    return Check("loadability", True, f"LeRobotDataset loads {ds.num_episodes} episodes, {n} frames")


def _per_episode(ctx: _Context, name: str) -> np.ndarray:
    """Column ``name`` in episode-sorted row order."""
    assert ctx.small is not None and ctx.order is not None
    return ctx.small[name][ctx.order]


def _bad_episodes(ctx: _Context, bad_rows: np.ndarray) -> np.ndarray:
    assert ctx.small is not None
    return np.unique(_per_episode(ctx, "episode_index")[bad_rows])


def _frame_layout(ctx: _Context) -> tuple[np.ndarray, np.ndarray]:
    """Per row (episode-sorted): its position in its episode, and that episode's length."""
    assert ctx.starts is not None and ctx.lengths is not None
    n = int(ctx.lengths.sum())
    return np.arange(n) - np.repeat(ctx.starts, ctx.lengths), np.repeat(ctx.lengths, ctx.lengths)


def _check_frames(ctx: _Context) -> Check:
    if ctx.small is None:
        return _skip("frames", ctx.data_error or "the data could not be read (see counts)")
    p = _Problems()
    pos, length = _frame_layout(ctx)
    is_last = _per_episode(ctx, "is_last")[:, 0]
    final = pos == length - 1
    bad = is_last != final
    if np.any(bad):
        eps = _bad_episodes(ctx, bad)
        p.add(f"{len(eps)} episodes do not have exactly one is_last frame at their end: {_examples(eps)}")
    action = _per_episode(ctx, "action")
    no_action = np.all(action == np.asarray(NO_ACTION), axis=1)
    bad = (is_last & ~no_action) | (~is_last & np.any(action < 0, axis=1))
    if np.any(bad):
        eps = _bad_episodes(ctx, bad)
        p.add(
            f"action is not -1s exactly on is_last frames: {int(bad.sum())} frames in {len(eps)} episodes "
            f"({_examples(eps)})"
        )
    done = _per_episode(ctx, "next.done")[:, 0]
    bad = done != (pos >= length - 2)
    if np.any(bad):
        eps = _bad_episodes(ctx, bad)
        p.add(
            f"next.done is not True exactly on the last action frame (and is_last) in {len(eps)} episodes: "
            f"{_examples(eps)}"
        )
    terminal = _per_episode(ctx, "is_terminal")[:, 0]
    bad = terminal & ~final
    if np.any(bad):
        eps = _bad_episodes(ctx, bad)
        p.add(f"is_terminal set before the last frame in {len(eps)} episodes: {_examples(eps)}")
    seed = _per_episode(ctx, "episode_seed")[:, 0]
    first_seed = seed[ctx.starts]
    bad = seed != np.repeat(first_seed, ctx.lengths)
    if np.any(bad):
        eps = _bad_episodes(ctx, bad)
        p.add(f"episode_seed changes within {len(eps)} episodes: {_examples(eps)}")
    kept = _typed_list(ctx.meta, "seeds", "kept")
    if kept is None:
        p.add("pixelds.json has no seeds.kept list of integers to compare episode_seed with")
    else:
        kept_arr = np.asarray(kept, dtype=np.int64)
        assert ctx.episodes is not None
        mismatched = [
            int(e)
            for e, s in zip(ctx.episodes, first_seed, strict=True)
            if not (0 <= e < len(kept_arr)) or kept_arr[e] != s
        ]
        if mismatched:
            p.add(
                f"episode_seed differs from pixelds.json seeds.kept[i] for {len(mismatched)} episodes: "
                f"{_examples(mismatched)}"
            )
        values, counts = np.unique(kept_arr, return_counts=True)
        if np.any(counts > 1):
            p.add(f"seeds.kept has repeated seeds: {_examples(values[counts > 1])}")
        out_of_range = kept_arr[(kept_arr < 0) | (kept_arr >= EVAL_SEED_START)]
        if len(out_of_range):
            p.add(
                f"{len(out_of_range)} seeds outside the dataset range [0, {EVAL_SEED_START:,}) "
                f"(evaluation seeds must never be trained on): {_examples(out_of_range)}"
            )
    values, counts = np.unique(first_seed, return_counts=True)
    if np.any(counts > 1):
        p.add(f"episodes in the data share a seed: {_examples(values[counts > 1])}")
    if np.any((first_seed < 0) | (first_seed >= EVAL_SEED_START)):
        p.add(f"episodes in the data use seeds outside [0, {EVAL_SEED_START:,})")
    n_ep = len(ctx.lengths) if ctx.lengths is not None else 0
    return p.check(
        "frames", f"{n_ep} episodes follow the frame conventions; seeds unique and < {EVAL_SEED_START:,}"
    )


def _check_tau_star(ctx: _Context) -> Check:
    if ctx.small is None:
        return _skip("tau_star", ctx.data_error or "the data could not be read (see counts)")
    p = _Problems()
    pos, length = _frame_layout(ctx)
    tau = _per_episode(ctx, "tau_star")[:, 0]
    success = _per_episode(ctx, "next.success")[:, 0]
    bad = tau < -1
    if np.any(bad):
        eps = _bad_episodes(ctx, bad)
        p.add(f"tau_star < -1 on {int(bad.sum())} frames in {len(eps)} episodes: {_examples(eps)}")
    final_rows = ctx.starts + ctx.lengths - 1
    successful = success[final_rows]
    in_success = np.repeat(successful, ctx.lengths)
    bad = in_success & (tau != length - 1 - pos)
    if np.any(bad):
        eps = _bad_episodes(ctx, bad)
        p.add(
            f"tau_star does not count down by 1 to 0 at the last frame in {len(eps)} of "
            f"{int(successful.sum())} successful episodes ({int(bad.sum())} frames): {_examples(eps)}"
        )
    prev_success = np.zeros_like(success)
    prev_success[1:] = success[:-1]
    bad = (pos >= 1) & ((tau == 0) != prev_success)
    if np.any(bad):
        eps = _bad_episodes(ctx, bad)
        p.add(
            f"tau_star == 0 does not coincide with next.success of the previous frame on {int(bad.sum())} "
            f"frames in {len(eps)} episodes: {_examples(eps)}"
        )
    return p.check(
        "tau_star",
        f"tau_star consistent on {int(ctx.lengths.sum())} frames "
        f"({int(successful.sum())} successful episodes)",
    )


def _check_split(ctx: _Context) -> Check:
    if ctx.meta is None:
        return _skip("split", "meta/pixelds.json could not be read (see structure)")
    p = _Problems()
    kept = _typed_list(ctx.meta, "seeds", "kept")
    if kept is None:
        return Check("split", False, "pixelds.json has no seeds.kept list of integers")
    modulus = _field(ctx.meta, "split", "valid_modulus")
    remainder = _field(ctx.meta, "split", "valid_remainder")
    if (modulus, remainder) != (VALID_MODULUS, VALID_REMAINDER):
        p.add(
            f"recorded split rule seed % {modulus} == {remainder} differs from the project rule "
            f"seed % {VALID_MODULUS} == {VALID_REMAINDER} (the evaluator enforces the latter)"
        )
    train = _typed_list(ctx.meta, "split", "train_episodes")
    valid = _typed_list(ctx.meta, "split", "valid_episodes")
    if train is None or valid is None:
        return Check("split", False, "pixelds.json split lacks train_episodes/valid_episodes integer lists")
    n = len(kept)
    if set(train) & set(valid):
        p.add(f"episodes in both train and valid: {_examples(sorted(set(train) & set(valid)))}")
    if len(set(train)) != len(train) or len(set(valid)) != len(valid):
        p.add("train_episodes or valid_episodes lists an episode twice")
    covered = set(train) | set(valid)
    if covered != set(range(n)):
        missing, extra = sorted(set(range(n)) - covered), sorted(covered - set(range(n)))
        p.add(
            f"split lists do not partition episodes 0..{n - 1} (missing {missing[:5]}, unknown {extra[:5]})"
        )
    want_valid = [i for i, s in enumerate(kept) if s % VALID_MODULUS == VALID_REMAINDER]
    want_train = sorted(set(range(n)) - set(want_valid))
    wrong = sorted((set(valid) ^ set(want_valid)) | (set(train) ^ set(want_train)))
    if wrong:
        p.add(f"{len(wrong)} episodes are listed in the wrong split for their seed: {_examples(wrong)}")
    return p.check(
        "split", f"{len(train)} train / {len(valid)} valid episodes, by seed % {modulus} == {remainder}"
    )


def _check_digest(ctx: _Context) -> Check:
    if ctx.small is None or ctx.shapes is None:
        return _skip("digest", ctx.data_error or "the data could not be read (see counts)")
    if not ctx.grouped:
        return _skip("digest", "episode rows are not contiguous (see counts)")
    recorded = _typed_list(ctx.meta, "digest", "episodes", valid=_str_list)
    if recorded is None:
        return Check("digest", False, "pixelds.json has no digest.episodes list of hex digests")
    p = _Problems()
    computed: dict[int, str] = {}
    try:
        for ep, frames in iter_episode_frames(ctx.data_files, ctx.shapes):
            if ep in computed:
                return Check("digest", False, f"episode {ep} appears in more than one run of rows")
            computed[ep] = episode_digest(frames)
    except Exception as exc:  # a column that cannot be decoded is a finding
        return Check("digest", False, f"cannot read the frames: {type(exc).__name__}: {exc}")
    order = sorted(computed)
    bad = [e for e in order if not (0 <= e < len(recorded)) or recorded[e] != computed[e]]
    if bad:
        p.add(f"{len(bad)} of {len(order)} episode digests differ from pixelds.json: {_examples(bad)}")
    missing = [i for i in range(len(recorded)) if i not in computed]
    if missing:
        p.add(f"{len(missing)} episodes listed in pixelds.json digests have no data: {_examples(missing)}")
    try:
        recorded_combined = combined_digest(recorded)
    except (TypeError, ValueError):
        recorded_combined = None
        p.add("pixelds.json digest.episodes holds values that are not hex digests")
    value = _field(ctx.meta, "digest", "value")
    if recorded_combined is not None and value != recorded_combined:
        p.add("pixelds.json digest.value is not the combined digest of its digest.episodes")
    ours = combined_digest([computed[e] for e in order])
    if value != ours and not p:
        p.add(f"combined digest {ours[:12]} differs from pixelds.json {str(value)[:12]}")
    return p.check("digest", f"{len(order)} episode digests and the combined digest {ours[:12]} match")


# ----------------------------------------------------------------------------- entry point
def validate(
    root: str | Path,
    *,
    load: bool = True,
    only: Iterable[str] | None = None,
    repo_id: str | None = None,
) -> ValidationReport:
    """Check the dataset at ``root``; a damaged dataset gives failing checks, not an exception.

    ``load=False`` skips the (slowest) stock-lerobot load; ``only`` restricts the report to some of
    :data:`CHECKS` (the checks they build on still run, unreported).
    """
    wanted = set(CHECKS) if only is None else set(only)
    unknown = wanted - set(CHECKS)
    if unknown:
        raise ValueError(f"unknown check(s) {sorted(unknown)}; valid: {', '.join(CHECKS)}")
    ctx = _Context(DatasetPaths(Path(root)))
    report = ValidationReport(root=Path(root))
    steps: list[tuple[str, Callable[[], Check]]] = [
        ("structure", lambda: _check_structure(ctx)),
        ("schema", lambda: _check_schema(ctx)),
        ("counts", lambda: _check_counts(ctx)),
        (
            "loadability",
            (lambda: _check_loadability(ctx, repo_id))
            if load
            else (lambda: _skip("loadability", "not requested (--no-load)")),
        ),
        ("frames", lambda: _check_frames(ctx)),
        ("tau_star", lambda: _check_tau_star(ctx)),
        ("split", lambda: _check_split(ctx)),
        ("digest", lambda: _check_digest(ctx)),
    ]
    last_needed = max(i for i, (name, _) in enumerate(steps) if name in wanted)
    for i, (name, fn) in enumerate(steps):
        if i > last_needed:
            break
        if name not in wanted and name not in ("structure", "schema", "counts"):
            continue
        t = time.perf_counter()
        try:
            check = fn()
        except Exception as exc:  # the report must come back whatever the damage
            check = Check(name, False, f"could not check: {type(exc).__name__}: {exc}")
        check.seconds = time.perf_counter() - t
        if name in wanted:
            report.checks.append(check)
    if ctx.small is not None and ctx.lengths is not None:
        report.episodes, report.frames = len(ctx.lengths), int(ctx.lengths.sum())
    return report


def format_report(report: ValidationReport) -> str:
    """The report as text: one PASS/FAIL/SKIP line per check, further problems indented, a summary."""
    width = max((len(c.name) for c in report.checks), default=0)
    lines = [f"pixelds validate {report.root}"]
    for c in report.checks:
        lines.append(f"{c.status}  {c.name:<{width}}  {c.message}")
        lines += [f"      {'':<{width}}  - {d}" for d in c.details[1:]]
    lines.append(report.summary())
    return "\n".join(lines)


__all__ = [
    "CHECKS",
    "Check",
    "ValidationReport",
    "column_to_numpy",
    "format_report",
    "iter_episode_frames",
    "schema_shapes",
    "validate",
]
