"""A stand-in for the Hugging Face Hub's servers (the only thing the tests may not reach): HfApi's
upload calls are recorded and resolve allow/ignore patterns against the real files with
huggingface_hub's own filter (plus the default ignore patterns, as upload_folder does), and
hf_hub_download serves what was uploaded."""

from __future__ import annotations

from pathlib import Path

from huggingface_hub import HfApi
from huggingface_hub.errors import EntryNotFoundError, RepositoryNotFoundError
from huggingface_hub.utils import filter_repo_objects
from huggingface_hub.utils._paths import DEFAULT_IGNORE_PATTERNS

SECRET = "hf_SECRET123"


def _hub_error(cls: type[Exception], message: str) -> Exception:
    """A huggingface_hub HTTP error as the Hub would raise it: huggingface-hub 1.x wants the HTTP
    response in the constructor, 0.x takes the message alone."""
    try:
        return cls(message)
    except TypeError:
        import httpx

        request = httpx.Request("GET", "https://huggingface.co/api")
        return cls(message, response=httpx.Response(404, request=request))


class FakeHub:
    """Records every HfApi call lerobot and pixelds make; resolves uploads against the real files."""

    def __init__(self, cache: Path) -> None:
        self.calls: list[tuple[str, dict]] = []
        self.uploaded: dict[str, bytes] = {}  # repo path -> content (folder uploads)
        self.card_uploads: list[bytes] = []  # README.md content pushed as a single file
        self.fail: dict[str, Exception] = {}
        self.repos: set[str] = set()  # created with create_repo
        self.cache = cache  # where downloads land, like the Hugging Face cache

    def names(self) -> list[str]:
        return [n for n, _ in self.calls]

    def kwargs(self, name: str) -> dict:
        found = [k for n, k in self.calls if n == name]
        assert len(found) == 1, f"{name}: {len(found)} calls"
        return found[0]

    def _record(self, name: str, kwargs: dict) -> None:
        self.calls.append((name, kwargs))
        if name in self.fail:
            raise self.fail[name]
        if name == "create_repo":
            self.repos.add(kwargs["repo_id"])

    def download(self, repo_id: str, filename: str, revision: str | None = None, **kwargs) -> str:
        """hf_hub_download from what was uploaded: a file in a snapshot folder of a cache."""
        self._record("hf_hub_download", {"repo_id": repo_id, "filename": filename, "revision": revision})
        if repo_id not in self.repos:
            raise _hub_error(
                RepositoryNotFoundError, f"404 Client Error: Repository Not Found for url: {repo_id}"
            )
        if filename not in self.uploaded:
            raise _hub_error(
                EntryNotFoundError, f"404 Client Error: Entry Not Found for url: {repo_id}/{filename}"
            )
        path = self.cache / repo_id.replace("/", "--") / "snapshots" / (revision or "main") / filename
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(self.uploaded[filename])
        return str(path)

    def _folder(self, name: str, kwargs: dict) -> None:
        self._record(name, kwargs)
        root = Path(kwargs["folder_path"]).expanduser().resolve()
        files = [p.relative_to(root).as_posix() for p in sorted(root.glob("**/*")) if p.is_file()]
        ignore = list(kwargs.get("ignore_patterns") or []) + DEFAULT_IGNORE_PATTERNS
        for f in filter_repo_objects(
            files, allow_patterns=kwargs.get("allow_patterns"), ignore_patterns=ignore
        ):
            self.uploaded[f] = (root / f).read_bytes()

    def install(self, monkeypatch) -> FakeHub:
        import huggingface_hub.repocard as repocard

        hub = self

        def method(name):
            def fake(self, *args, **kwargs):
                if args:  # positional repo_id (create_tag / delete_tag)
                    kwargs = {"repo_id": args[0], **kwargs}
                if name in ("upload_folder", "upload_large_folder"):
                    return hub._folder(name, kwargs)
                return hub._record(name, kwargs)

            return fake

        for name in ("create_repo", "create_branch", "upload_folder", "create_tag"):
            monkeypatch.setattr(HfApi, name, method(name))
        # huggingface-hub 2.x has no upload_large_folder; a call to it must still be seen.
        monkeypatch.setattr(HfApi, "upload_large_folder", method("upload_large_folder"), raising=False)
        monkeypatch.setattr(HfApi, "delete_tag", method("delete_tag"))

        def upload_file(*args, **kwargs):
            hub._record("upload_file", kwargs)
            src = kwargs["path_or_fileobj"]
            hub.card_uploads.append(Path(src).read_bytes() if isinstance(src, str) else bytes(src))

        monkeypatch.setattr(HfApi, "upload_file", lambda self, **kw: upload_file(**kw))
        # RepoCard.push_to_hub calls the module-level upload_file bound at import time, and validates
        # the card's YAML with a POST to the Hub: both replaced here.
        monkeypatch.setattr(repocard, "upload_file", upload_file)
        monkeypatch.setattr(repocard.RepoCard, "validate", lambda self, repo_type=None: None)
        # Downloads: pixelds imports hf_hub_download at call time, lerobot at import time.
        import huggingface_hub

        monkeypatch.setattr(huggingface_hub, "hf_hub_download", hub.download)
        for module in ("lerobot.configs.policies", "lerobot.policies.pretrained"):
            monkeypatch.setattr(f"{module}.hf_hub_download", hub.download)
        return self
