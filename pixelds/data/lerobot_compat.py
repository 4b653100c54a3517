"""Every place pixelds touches lerobot, huggingface_hub or datasets beyond their plain public calls.

Two stacks are supported:

* **Python 3.11, lerobot 0.4.4, huggingface-hub 0.35** (the default install, exact pins);
* **Python >= 3.12, lerobot 0.6.x or 0.7.x, huggingface-hub 1.x or 2.x** (``scripts/setup_py312.sh``).

Both write and read the same LeRobot v3.0 format. What moved between them is handled here only
(lerobot 0.4.4 first, then 0.6 / 0.7):

* the functions ``save_episode`` looks up per episode (patched by ``lerobot_io.fast_save``):
  ``compute_episode_stats`` and ``embed_images`` in ``lerobot_dataset``, then in ``dataset_writer``;
* ``LeRobotDataset`` returns depth maps in millimetres from 0.6 on (``depth_output_unit="mm"``, the
  default), in metres on 0.4.4; :func:`open_lerobot_dataset` asks for metres everywhere;
* ``write_info``: ``datasets.utils`` taking a dict, then ``datasets.io_utils`` taking a ``DatasetInfo``;
  ``write_stats``: ``datasets.utils``, then ``datasets.io_utils``;
* the Hub look-ups made while opening a dataset: ``snapshot_download`` and ``get_safe_version`` in
  ``lerobot_dataset``, then also (or only) in ``dataset_metadata``, with ``sync_bucket``;
* the ``ignore_patterns`` of ``push_to_hub``: ``["images/"]``, in 0.7 also ``"scores/.*"``;
* ``push_to_hub(upload_large_folder=True)``: ``HfApi.upload_large_folder`` up to 0.6 (where the installed
  huggingface-hub has it); 0.7 ignores the flag and always calls ``upload_folder``;
* Hub transport errors: ``requests`` (huggingface-hub 0.x), then ``httpx`` (1.x and later);
* depth-map image features (``info.is_depth_map``): lerobot 0.6+ writes their frames as float32 TIFF;
  0.4.4 names every image frame ``.png``, which cannot hold float32, so :func:`create_dataset` renames
  them ``.tiff`` there (reading needs nothing: both decode the embedded bytes with PIL, "F" mode);
* ``aggregate_stats``: 0.4.4 demands (3, 1, 1) statistics of any feature named "image", 0.6+ also
  takes (1, 1, 1), what a depth map has (:func:`aggregate_stats`);
* ``aggregate_datasets`` takes ``concatenate_data`` from 0.6 on; pixelds keeps its own merge
  (:func:`lerobot_aggregate` says why).

The installed lerobot version is read once, from the package metadata (importing nothing), into
:data:`LEROBOT_VERSION`; :data:`LEROBOT_API` names the branch taken (``"0.4"`` or ``"0.6+"``).
"""

from __future__ import annotations

import contextlib
import importlib
import importlib.metadata
import re
from collections.abc import Callable, Iterator
from pathlib import Path


def _version_tuple(text: str) -> tuple[int, ...]:
    return tuple(int(x) for x in re.findall(r"\d+", text)[:3])


LEROBOT_VERSION: str = importlib.metadata.version("lerobot")
HUB_VERSION: str = importlib.metadata.version("huggingface-hub")
_LR = _version_tuple(LEROBOT_VERSION)
SPLIT_API = _LR >= (0, 6)  # lerobot 0.6 split LeRobotDataset into metadata/reader/writer modules
LEROBOT_API = "0.6+" if SPLIT_API else "0.4"


# ----------------------------------------------------------------------------- public lerobot API
def lerobot_dataset_class():
    """``LeRobotDataset``."""
    if SPLIT_API:
        from lerobot.datasets import LeRobotDataset
    else:
        from lerobot.datasets.lerobot_dataset import LeRobotDataset
    return LeRobotDataset


def open_lerobot_dataset(repo_id: str, root: Path | str, **kwargs):
    """``LeRobotDataset(repo_id, root=root, ...)`` with depth maps in metres, as stored: lerobot 0.6+
    converts them to millimetres unless told ``depth_output_unit="m"``; 0.4.4 does not convert."""
    if SPLIT_API:
        kwargs.setdefault("depth_output_unit", "m")
    return lerobot_dataset_class()(repo_id, root=root, **kwargs)


def default_quantiles() -> list[float]:
    from lerobot.datasets.compute_stats import DEFAULT_QUANTILES

    return list(DEFAULT_QUANTILES)


def aggregate_stats(stats_list: list[dict]) -> dict:
    """lerobot's ``aggregate_stats``. lerobot 0.4.4 refuses statistics of shape (1, 1, 1) for a feature
    whose name contains "image" (it knows RGB only); 0.6+ accepts them for depth maps, so under 0.4.4
    such features are aggregated by lerobot's same code under a name without "image"."""
    from lerobot.datasets.compute_stats import aggregate_stats as agg

    if SPLIT_API:
        return agg(stats_list)
    one_channel = {
        k for stats in stats_list for k, v in stats.items()
        if "image" in k and any(getattr(x, "shape", None) == (1, 1, 1) for x in v.values())
    }  # fmt: skip
    if not one_channel:
        return agg(stats_list)
    alias = {k: f"pixelds_depth_map_{i}" for i, k in enumerate(sorted(one_channel))}
    back = {v: k for k, v in alias.items()}
    out = agg([{alias.get(k, k): v for k, v in stats.items()} for stats in stats_list])
    return {back.get(k, k): v for k, v in out.items()}


def write_info(info: dict, root: Path) -> None:
    """Write ``meta/info.json`` from a plain dict, with lerobot's own writer."""
    if SPLIT_API:
        from lerobot.datasets.io_utils import write_info as write
        from lerobot.datasets.utils import DatasetInfo

        write(DatasetInfo.from_dict(info), Path(root))
    else:
        from lerobot.datasets.utils import write_info as write

        write(info, Path(root))


def write_stats(stats: dict, root: Path) -> None:
    """Write ``meta/stats.json`` with lerobot's own writer."""
    if SPLIT_API:
        from lerobot.datasets.io_utils import write_stats as write
    else:
        from lerobot.datasets.utils import write_stats as write
    write(stats, Path(root))


# ----------------------------------------------------------------------------- writing episodes
def _writer_module():
    """The module whose globals ``save_episode`` looks ``compute_episode_stats``/``embed_images`` up in."""
    name = "lerobot.datasets.dataset_writer" if SPLIT_API else "lerobot.datasets.lerobot_dataset"
    return importlib.import_module(name)


def writer_functions() -> tuple[Callable, Callable]:
    """lerobot's own ``(compute_episode_stats, embed_images)`` as ``save_episode`` calls them."""
    mod = _writer_module()
    return mod.compute_episode_stats, mod.embed_images


@contextlib.contextmanager
def replaced_writer_functions(compute_episode_stats: Callable, embed_images: Callable) -> Iterator[None]:
    """While inside: ``save_episode`` calls these instead of lerobot's (see ``lerobot_io.fast_save``),
    and, under lerobot 0.4.4, :func:`aggregate_stats` to add each episode's statistics."""
    mod = _writer_module()
    saved = mod.compute_episode_stats, mod.embed_images, mod.__dict__.get("aggregate_stats")
    mod.compute_episode_stats, mod.embed_images = compute_episode_stats, embed_images
    if not SPLIT_API:
        mod.aggregate_stats = aggregate_stats
    try:
        yield
    finally:
        mod.compute_episode_stats, mod.embed_images = saved[:2]
        if not SPLIT_API:
            mod.aggregate_stats = saved[2]


def create_dataset(repo_id: str, fps: int, features: dict, root: Path):
    """A new, empty ``LeRobotDataset`` in image mode at ``root``. Under lerobot 0.4.4 its depth-map
    frames get a ``.tiff`` name, as lerobot 0.6+ gives them itself."""
    dataset = lerobot_dataset_class().create(repo_id, fps=fps, features=features, root=root, use_videos=False)
    if not SPLIT_API:
        depth_keys = {k for k, f in features.items() if (f.get("info") or {}).get("is_depth_map")}
        original = dataset._get_image_file_path

        def image_file_path(episode_index: int, image_key: str, frame_index: int) -> Path:
            path = original(episode_index, image_key, frame_index)
            return path.with_suffix(".tiff") if image_key in depth_keys else path

        dataset._get_image_file_path = image_file_path
    return dataset


@contextlib.contextmanager
def random_fingerprints() -> Iterator[None]:
    """While inside: ``datasets.Dataset.from_dict`` names its (unused) cache entry with a random
    fingerprint, as ``datasets`` does when caching is off, instead of pickling the whole table."""
    import datasets.arrow_dataset as arrow_dataset
    from datasets.fingerprint import generate_random_fingerprint

    saved = arrow_dataset.generate_fingerprint
    arrow_dataset.generate_fingerprint = lambda dataset: generate_random_fingerprint()
    try:
        yield
    finally:
        arrow_dataset.generate_fingerprint = saved


# ----------------------------------------------------------------------------- merging
def lerobot_aggregate(roots: list[Path], out_root: Path) -> None:
    """lerobot's own ``aggregate_datasets`` of whole datasets, in its most permissive mode: from 0.6 on,
    ``concatenate_data=False`` copies each source data file on its own instead of concatenating them.

    pixelds does not merge with it: it copies the depth-map frames, but 0.4.4 then refuses 1-channel
    image statistics. ``pixelds.data.merge`` merges in Arrow instead; a test calls this to notice when
    lerobot can."""
    import inspect

    if SPLIT_API:
        from lerobot.datasets import aggregate_datasets
    else:
        from lerobot.datasets.aggregate import aggregate_datasets
    kwargs = {}
    if "concatenate_data" in inspect.signature(aggregate_datasets).parameters:
        kwargs["concatenate_data"] = False
    aggregate_datasets(
        repo_ids=[f"local/src{i}" for i in range(len(roots))],
        aggr_repo_id="local/merged",
        roots=[Path(r) for r in roots],
        aggr_root=Path(out_root),
        **kwargs,
    )


# ----------------------------------------------------------------------------- loading
def _loading_modules() -> list:
    names = ["lerobot.datasets.lerobot_dataset"]
    if SPLIT_API:
        names.append("lerobot.datasets.dataset_metadata")
    return [importlib.import_module(n) for n in names]


HUB_LOOKUPS = ("snapshot_download", "get_safe_version", "sync_bucket")


@contextlib.contextmanager
def no_hub_while_loading(refuse: Callable) -> Iterator[None]:
    """While inside: every Hub look-up lerobot makes when it opens a dataset (its fall-back download,
    the version-tag query) calls ``refuse`` instead."""
    saved = []
    for mod in _loading_modules():
        for name in HUB_LOOKUPS:
            if hasattr(mod, name):
                saved.append((mod, name, getattr(mod, name)))
                setattr(mod, name, refuse)
    try:
        yield
    finally:
        for mod, name, value in saved:
            setattr(mod, name, value)


def download_dataset(repo_id: str, allow_patterns: list[str]) -> Path:
    """A Hub dataset repo's files (``allow_patterns`` only) in the Hugging Face cache."""
    from huggingface_hub import snapshot_download

    return Path(snapshot_download(repo_id=repo_id, repo_type="dataset", allow_patterns=allow_patterns))


# ----------------------------------------------------------------------------- publishing
def push_ignore_patterns() -> list[str]:
    """The ``ignore_patterns`` lerobot's ``push_to_hub`` passes to ``upload_folder`` itself."""
    if _LR >= (0, 7):
        from lerobot.datasets.utils import SCORES_DIR

        return ["images/", f"{SCORES_DIR}/.*"]
    return ["images/"]


def hub_default_ignore_patterns() -> list[str]:
    """The patterns ``HfApi.upload_folder`` always adds (``.git/``, ``.cache/huggingface`` ...)."""
    from huggingface_hub.utils._paths import DEFAULT_IGNORE_PATTERNS

    return list(DEFAULT_IGNORE_PATTERNS)


def filter_repo_objects(files: list[str], allow_patterns: list[str], ignore_patterns: list[str]) -> list[str]:
    """huggingface_hub's own allow/ignore filter, as ``upload_folder`` applies it."""
    from huggingface_hub.utils import filter_repo_objects as filt

    return list(filt(files, allow_patterns=allow_patterns, ignore_patterns=ignore_patterns))


def large_folder_upload() -> bool:
    """Whether ``push_to_hub(upload_large_folder=True)`` really uses ``HfApi.upload_large_folder``:
    lerobot 0.7 ignores the flag, and huggingface-hub 2.x has no such method."""
    from huggingface_hub import HfApi

    return _LR < (0, 7) and hasattr(HfApi, "upload_large_folder")


@contextlib.contextmanager
def card_builder(build: Callable) -> Iterator[None]:
    """While inside: lerobot's ``push_to_hub`` builds its dataset card with ``build(*args, **kwargs)``."""
    import lerobot.datasets.lerobot_dataset as lds

    saved = lds.create_lerobot_dataset_card
    lds.create_lerobot_dataset_card = build
    try:
        yield
    finally:
        lds.create_lerobot_dataset_card = saved


def hub_errors() -> tuple[type[BaseException], ...]:
    """The exceptions a failed Hub call raises (HTTP status errors and transport errors)."""
    from huggingface_hub.errors import HfHubHTTPError

    found: list[type[BaseException]] = [HfHubHTTPError]
    for module, name in (("requests", "RequestException"), ("httpx", "HTTPError")):
        with contextlib.suppress(ImportError, AttributeError):
            found.append(getattr(importlib.import_module(module), name))
    return tuple(found)


def describe() -> str:
    return f"lerobot {LEROBOT_VERSION} (API {LEROBOT_API}), huggingface-hub {HUB_VERSION}"


__all__ = [
    "HUB_VERSION",
    "LEROBOT_API",
    "LEROBOT_VERSION",
    "SPLIT_API",
    "aggregate_stats",
    "card_builder",
    "create_dataset",
    "default_quantiles",
    "describe",
    "download_dataset",
    "filter_repo_objects",
    "hub_default_ignore_patterns",
    "hub_errors",
    "large_folder_upload",
    "lerobot_dataset_class",
    "open_lerobot_dataset",
    "lerobot_aggregate",
    "no_hub_while_loading",
    "push_ignore_patterns",
    "random_fingerprints",
    "replaced_writer_functions",
    "write_info",
    "write_stats",
    "writer_functions",
]
