"""Publishing a dataset on the Hugging Face Hub with lerobot's own ``LeRobotDataset.push_to_hub``.

lerobot 0.4.4's ``push_to_hub`` does four things: ``create_repo``, ``create_branch`` (with
``--branch``), ``upload_folder(root, allow_patterns=..., ignore_patterns=["images/"])``, then it builds
its own generic card from ``meta/info.json`` and uploads it as ``README.md``, and moves the ``v3.0``
tag (lerobot 0.6 and 0.7 do the same; 0.7 also ignores ``scores/.*`` and always uses ``upload_folder``:
see :mod:`pixelds.data.lerobot_compat`). Left alone, that would upload everything in the folder,
``.pixelds/`` (locks, shards, merges in progress) included, and replace our card with lerobot's.
So :func:`push_dataset`:

* uploads only :data:`ALLOW_PATTERNS` (the LeRobot files, ``README.md`` and ``preview.png``): lerobot
  takes no extra ignore patterns, but an allow list leaves out everything else, ``.pixelds/`` and the
  ``.name.tmp-PID`` files of interrupted atomic writes included (:func:`plan_upload` shows the result);
* hands lerobot our card in place of its own for the duration of the call, so the card commit lerobot
  makes carries our ``README.md`` (identical to the one just uploaded, so the Hub skips it as empty)
  and lerobot's card never reaches the Hub, not even for a moment;
* loads the dataset with the *target* repo id (the id given to ``pixelds generate`` lives only in that
  process; nothing on disk records it), and local-only: should the folder not load by itself, lerobot
  would otherwise download the target repo *into* the dataset folder;
* with ``--branch``, creates the branch from ``main`` (lerobot starts it from the ``v3.0`` tag, which
  a new repo does not have) and leaves the ``v3.0`` tag alone: lerobot would move it to the branch, and
  ``LeRobotDataset(repo_id)`` loads ``v3.0`` by default, so a test push would become what every user
  gets.

The token is resolved by huggingface_hub itself (``HF_TOKEN``, then the ``hf auth login`` /
``huggingface-cli login`` file). pixelds only asks whether there is one, so that a missing token fails
in one line before anything is created; it never holds, passes, prints or writes the token.
"""

from __future__ import annotations

import contextlib
import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from pixelds.data import lerobot_compat as compat
from pixelds.data.cards.card import (
    CARD_NAME,
    DEFAULT_LICENSE,
    PREVIEW_NAME,
    card_marker,
    load_dataset_meta,
    write_card_unlocked,
)
from pixelds.data.layout import DatasetPaths, writer_lock
from pixelds.errors import PixeldsError

# What goes up: the LeRobot v3.0 files and the card. ``*`` matches ``/`` in these (fnmatch), so
# "meta/*.parquet" covers meta/episodes/chunk-*/file-*.parquet; nothing here can match a path under
# ".pixelds/" or a ".name.tmp-PID" leftover.
ALLOW_PATTERNS = [
    "data/*.parquet",
    "meta/*.json",
    "meta/*.parquet",
    "videos/*.mp4",
    CARD_NAME,
    PREVIEW_NAME,
]
REQUIRED_FILES = ["meta/info.json", "meta/pixelds.json", "meta/stats.json", "meta/tasks.parquet", CARD_NAME]


@dataclass
class PushResult:
    repo_id: str
    branch: str | None
    files: list[str]
    bytes: int
    card_rendered: bool = False
    uploaded: bool = False
    notes: list[str] = field(default_factory=list)
    repo_type: str = "dataset"

    @property
    def url(self) -> str:
        base = f"https://huggingface.co/{'datasets/' if self.repo_type == 'dataset' else ''}{self.repo_id}"
        return f"{base}/tree/{self.branch}" if self.branch else base


# ----------------------------------------------------------------------------- what would go up
def plan_upload(root: str | Path) -> list[str]:
    """The repo paths ``push_to_hub`` would upload from ``root``, resolved exactly as
    ``HfApi.upload_folder`` does (its file walk and ``filter_repo_objects`` with the ignore patterns the
    installed lerobot passes plus huggingface_hub's defaults)."""
    root = Path(root).expanduser().resolve()
    files = [p.relative_to(root).as_posix() for p in sorted(root.glob("**/*")) if p.is_file()]
    chosen = compat.filter_repo_objects(
        files,
        allow_patterns=ALLOW_PATTERNS,
        ignore_patterns=[*compat.push_ignore_patterns(), *compat.hub_default_ignore_patterns()],
    )
    leaked = [f for f in chosen if ".pixelds" in Path(f).parts or Path(f).name.startswith(".")]
    if leaked:  # hidden files that happen to match (never written by pixelds or lerobot)
        raise PixeldsError(f"{root}: refusing to upload hidden or work-area files: {', '.join(leaked[:3])}")
    return chosen


def check_publishable(root: str | Path) -> tuple[dict, dict]:
    """``(info, pixelds meta)`` when ``root`` is a complete dataset; PixeldsError (one line) otherwise.

    Cheap checks (metadata only, no frames read), aimed at what a kill or a half-finished run leaves:
    missing metadata, an interrupted merge, un-merged shards, and counts that disagree between
    ``info.json``, ``pixelds.json``, ``meta/episodes`` and the data files.
    """
    import pyarrow.parquet as pq

    paths = DatasetPaths(Path(root))
    info, meta = load_dataset_meta(paths.root)
    if info.get("codebase_version") != "v3.0":
        raise PixeldsError(f"{paths.root}: LeRobot format {info.get('codebase_version')!r}, expected 'v3.0'")
    if paths.shards.is_dir() and any(paths.shards.iterdir()):
        raise PixeldsError(
            f"{paths.root} has un-merged shards from an unfinished `pixelds generate`; "
            f"finish it with `pixelds generate --resume --out {paths.root} ...` first"
        )
    data_files = sorted(paths.data.glob("*/*.parquet"))
    ep_files = sorted((paths.meta / "episodes").glob("*/*.parquet"))
    if not data_files or not ep_files:
        raise PixeldsError(f"{paths.root}: no data/ or meta/episodes/ parquet files")
    try:
        frames = sum(pq.read_metadata(f).num_rows for f in data_files)
        episodes = sum(pq.read_metadata(f).num_rows for f in ep_files)
    except Exception as exc:  # pyarrow raises its own types for a truncated or corrupt file
        raise PixeldsError(f"{paths.root}: unreadable parquet file ({exc})") from exc
    want_ep, want_fr = meta["counts"]["episodes"], meta["counts"]["frames"]
    if not (
        episodes == info.get("total_episodes") == want_ep and frames == info.get("total_frames") == want_fr
    ):
        raise PixeldsError(
            f"{paths.root} is inconsistent: {episodes} episodes / {frames} frames on disk, "
            f"info.json says {info.get('total_episodes')} / {info.get('total_frames')}, "
            f"pixelds.json {want_ep} / {want_fr}"
        )
    return info, meta


def looks_like_repo_id(text: str) -> bool:
    """``namespace/name`` with no local meaning: a Hugging Face Hub repo (the one rule for telling a
    Hub id from a path, for datasets and policies alike)."""
    return bool(re.fullmatch(r"[\w.-]+/[\w.-]+", text)) and not text.startswith(".")


def check_repo_id(repo_id: str) -> None:
    """ValueError unless ``repo_id`` is a valid ``namespace/name`` (a bare name would work for
    create_repo but not for the tag and branch calls lerobot makes)."""
    from huggingface_hub.utils import HFValidationError, validate_repo_id

    try:
        validate_repo_id(repo_id)
    except HFValidationError as exc:
        raise ValueError(f"invalid --repo-id {repo_id!r}: {exc}") from None
    if not looks_like_repo_id(repo_id):
        raise ValueError(f"--repo-id must be 'namespace/name' (your user or organisation), got {repo_id!r}")


def check_token() -> None:
    """PixeldsError unless huggingface_hub can find a token (without reading it out)."""
    from huggingface_hub import constants, get_token

    if get_token() is None:
        raise PixeldsError(
            "no Hugging Face token found: set HF_TOKEN or run `hf auth login` "
            "(huggingface-cli login); nothing was uploaded"
        )
    if constants.HF_HUB_DISABLE_IMPLICIT_TOKEN:
        raise PixeldsError(
            "HF_HUB_DISABLE_IMPLICIT_TOKEN is set, so the token would not be sent; unset it to push"
        )


# ----------------------------------------------------------------------------- the card
def ensure_card(root: Path, repo_id: str, license: str | None) -> tuple[str, bool, str | None]:
    """``(README text, rendered now?, note)``: our card for ``repo_id``, rendered when it is missing,
    stale (the dataset changed since) or made for another repo id. A README.md that is not a pixelds
    card is refused rather than overwritten: it may be someone's hand-written card."""
    readme, preview = root / CARD_NAME, root / PREVIEW_NAME
    _, meta = load_dataset_meta(root)
    reason = None
    if not readme.is_file():
        reason = "no README.md"
    else:
        marker = card_marker(readme.read_text(encoding="utf-8"))
        if marker is None:
            raise PixeldsError(
                f"{readme} is not a pixelds card; run `pixelds card {root}` to replace it, or move it away"
            )
        if marker.get("digest") != meta["digest"]["value"] or marker.get("format") != meta.get("format"):
            reason = "README.md describes an earlier state of the dataset"
        elif marker.get("repo_id") != repo_id:
            rendered_for = marker.get("repo_id")
            reason = (
                f"README.md was rendered for {f'repo id {rendered_for}' if rendered_for else 'no repo id'}"
            )
        elif license is not None and marker.get("license") != license:
            reason = f"README.md has license {marker.get('license')}"
        elif not preview.is_file():
            reason = "no preview.png"
        license = license or marker.get("license")
    if reason is None:
        return readme.read_text(encoding="utf-8"), False, None
    res = write_card_unlocked(root, repo_id=repo_id, license=license or DEFAULT_LICENSE)
    return res.text, True, f"{reason}: rendered the card again"


@contextlib.contextmanager
def _our_card(text: str) -> Iterator[list[int]]:
    """Make lerobot's push_to_hub build ``text`` as the dataset card instead of its generic one."""
    from huggingface_hub import DatasetCard

    calls: list[int] = []

    class VerbatimCard(DatasetCard):
        # RepoCard re-serialises its YAML front matter; upload the README's bytes as they are.
        def __str__(self) -> str:
            return text

    def card(*args, **kwargs) -> DatasetCard:
        calls.append(1)
        return VerbatimCard(text)

    with compat.card_builder(card):
        yield calls


@contextlib.contextmanager
def _local_only(root: Path) -> Iterator[None]:
    """While loading: turn lerobot's fall-back download (into ``root``!) into a clear error."""

    def refuse(*args, **kwargs):
        raise PixeldsError(f"lerobot cannot load {root} from disk (it would download it); not pushing")

    with compat.no_hub_while_loading(refuse):
        yield


# ----------------------------------------------------------------------------- entry point
def push_dataset(
    root: str | Path,
    repo_id: str,
    *,
    private: bool = False,
    branch: str | None = None,
    license: str | None = None,
    large_folder: bool = False,
    dry_run: bool = False,
    log: Callable[[str], None] = print,
) -> PushResult:
    """Publish the dataset at ``root`` as the Hub dataset ``repo_id`` (see the module docstring).

    ``license`` only matters when the card has to be rendered (default: the card's own, else MIT).
    ``dry_run`` checks everything, renders the card if needed and returns the file list, without a
    token and without contacting the Hub.
    """
    paths = DatasetPaths(Path(root).expanduser())
    check_repo_id(repo_id)
    if branch is not None and (not branch.strip() or branch != branch.strip()):
        raise ValueError(f"invalid --branch {branch!r}")
    if not dry_run:
        check_token()  # before anything is created, locally or on the Hub
    load_dataset_meta(paths.root)  # a clear error for a non-dataset before taking its lock
    with writer_lock(paths):  # no `pixelds generate` may change the files while they go up
        check_publishable(paths.root)
        text, rendered, note = ensure_card(paths.root, repo_id, license)
        files = plan_upload(paths.root)
        missing = [f for f in REQUIRED_FILES if f not in files]
        if not any(f.startswith("data/") for f in files):
            missing.append("data/*/*.parquet")
        if missing:
            raise PixeldsError(f"{paths.root}: would upload without {', '.join(missing)}; not pushing")
        size = sum((paths.root / f).stat().st_size for f in files)
        result = PushResult(repo_id, branch, files, size, card_rendered=rendered)
        if note:
            result.notes.append(note)
        if dry_run:
            return result
        with _local_only(paths.root):
            ds = compat.lerobot_dataset_class()(repo_id, root=paths.root)
        if ds.repo_id != repo_id or ds.meta.repo_id != repo_id:  # pragma: no cover - lerobot contract
            raise RuntimeError("lerobot did not keep the target repo id")
        if branch:
            ds.revision = None  # start the branch from main: a new repo has no v3.0 tag to start from
        if large_folder and not compat.large_folder_upload():
            result.notes.append(
                f"--large-folder has no effect with {compat.describe()}: lerobot uploads with upload_folder"
            )
        log(f"uploading {len(files)} files ({size / 2**20:.1f} MiB) to {result.url}")
        try:
            with _our_card(text) as card_calls:
                ds.push_to_hub(
                    branch=branch,
                    private=private,
                    allow_patterns=list(ALLOW_PATTERNS),
                    upload_large_folder=large_folder,
                    tag_version=branch is None,
                    license=license or DEFAULT_LICENSE,
                )
        except compat.hub_errors() as exc:
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise PixeldsError(f"upload to {repo_id} failed: {first}") from None
        if not card_calls:  # pragma: no cover - a lerobot upgrade changed how it writes its card
            result.notes.append("lerobot did not build a card; README.md was uploaded as a file only")
        result.uploaded = True
    return result


__all__ = [
    "ALLOW_PATTERNS",
    "PushResult",
    "check_publishable",
    "check_repo_id",
    "check_token",
    "ensure_card",
    "plan_upload",
    "push_dataset",
]
