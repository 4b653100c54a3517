"""Where a network comes from: a local run / checkpoint / network folder, or a Hub model repo
(``namespace/name``, published with ``pixelds push RUN``) whose two files are downloaded into the
Hugging Face cache. ``pixelds eval``, a recipe's ``init:`` and ``pixelds.load_policy`` all resolve here."""

from __future__ import annotations

from pathlib import Path

from pixelds.data.hub import looks_like_repo_id
from pixelds.errors import PixeldsError
from pixelds.learning.networks.checkpoint import CONFIG_FILE, WEIGHTS_FILE, read_checkpoint_config
from pixelds.learning.run_dir import find_network

HUB_FILES = (CONFIG_FILE, WEIGHTS_FILE)


def resolve_network(source: str | Path, revision: str | None = None) -> Path:
    """The network folder behind ``source``: a local run / checkpoint / network folder, or the files of
    a Hub model repo (downloaded into the Hugging Face cache; a local folder of that name wins)."""
    path = Path(source).expanduser()
    if path.exists():
        return find_network(path)
    if not looks_like_repo_id(str(source)):
        raise ValueError(f"{source}: no such folder, and not a Hub model id ('namespace/name')")
    try:
        return download_network(str(source), revision)
    except PixeldsError as exc:
        raise PixeldsError(f"no local folder {source}, and {exc}") from None


def resolve_init(source: str) -> Path:
    """The network folder of a recipe's ``init:``; a problem is one line that names the key."""
    try:
        return resolve_network(source)
    except (ValueError, PixeldsError) as exc:
        raise PixeldsError(f"init: {exc}") from None


def download_network(repo_id: str, revision: str | None = None) -> Path:
    """Fetch ``config.json`` and, once it says the repo holds a pixelds network, ``model.safetensors``
    of a Hub model repo; the folder holding them."""
    from huggingface_hub import hf_hub_download
    from huggingface_hub.errors import (
        EntryNotFoundError,
        HfHubHTTPError,
        LocalEntryNotFoundError,
        RepositoryNotFoundError,
        RevisionNotFoundError,
    )

    paths = []
    for name in HUB_FILES:
        try:
            paths.append(Path(hf_hub_download(repo_id=repo_id, filename=name, revision=revision)))
        except RepositoryNotFoundError:
            raise PixeldsError(
                f"{repo_id}: no such model on the Hub (or it is private and your token cannot read it)"
            ) from None
        except RevisionNotFoundError:
            raise PixeldsError(f"{repo_id}: no revision {revision!r}") from None
        except LocalEntryNotFoundError:  # a subclass of EntryNotFoundError: offline, and not in the cache
            raise PixeldsError(
                f"{repo_id}: {name} is not in the Hugging Face cache and the Hub cannot be reached"
            ) from None
        except EntryNotFoundError:
            raise PixeldsError(f"{repo_id}: has no {name}; not a pixelds policy repo") from None
        except (HfHubHTTPError, OSError) as exc:
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise PixeldsError(f"{repo_id}: cannot download {name} ({first})") from None
        if name == CONFIG_FILE:
            try:
                read_checkpoint_config(paths[0].parent)
            except ValueError as exc:
                raise PixeldsError(f"{repo_id}: not a pixelds policy repo ({exc})") from None
    folder = paths[0].parent
    if paths[1].parent != folder:  # both files of one revision share a snapshot folder
        raise PixeldsError(f"{repo_id}: config.json and model.safetensors came from different revisions")
    return folder
