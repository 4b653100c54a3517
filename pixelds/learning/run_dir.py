"""A run folder: the resolved config, ``metrics.csv``, checkpoints, and resuming after a kill.

::

    RUN/
      .lock                  held by the process training in RUN: a second one is refused
      config.yaml            the resolved training config; a resume must match it (name, threads aside)
      metrics.csv            one row per online episode (and per logging interval of pretraining)
      eval_info.json         final held-out evaluation
      checkpoints/LATEST     name of the newest checkpoint (a resume takes the newest intact one)
      checkpoints/ckpt-<updates>-<episode>/
        network/ target/     safetensors + config.json (pixelds.learning.networks format)
        best/                the best network on the selection seeds so far (eval.valid_episodes > 0)
        ema/                 the moving average of the weights, the network that acts (online.ema > 0)
        optim.pt             optimizer and RNG states
        state.json           counters (phase, episode, env steps, updates, selection) and RNG states
        buffer.npz           replay buffer (unless save_buffer: false)
      checkpoints/damaged/   checkpoints a resume passed over because a file in them did not read
      curve/ckpt-<updates>-<episode>/
                             the network each test evaluation of the curve scored (safetensors +
                             config.json, ~1 MB), kept after its checkpoint is pruned, so that a point
                             can be scored again on more test seeds

A checkpoint is written to a temporary folder and renamed, and LATEST is replaced atomically, so a
kill leaves the previous checkpoint usable. A checkpoint damaged afterwards (truncated, a file gone)
is passed over for the one before it, with one line on stderr, by resume and eval alike.
"""

from __future__ import annotations

import csv
import fcntl
import io
import json
import os
import shutil
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from pixelds.atomic import write_text_atomic
from pixelds.errors import PixeldsError
from pixelds.typed_config import ConfigError, from_dict, to_dict

if TYPE_CHECKING:
    import numpy as np
    import torch

    from pixelds.learning.config import TrainConfig
    from pixelds.learning.networks import PixelQNetwork

# How a run is named or executes, or the sweep around it, not what it computes: a resume may change these
# (fewer threads on a busy box; a variant renamed, or one added to the recipe since, its own overrides
# already applied).
EXECUTION_KEYS = ("name", "threads", "seeds", "variants", "save_buffer")
NETWORK_PARTS = ("network", "target", "best", "ema")  # the network folders a checkpoint may hold


def _identity(config: dict) -> dict:
    """What a run computes: its config without the execution keys."""
    return {k: v for k, v in config.items() if k not in EXECUTION_KEYS}


def _with_defaults(cls: type, stored: dict) -> dict:
    """A run's stored config with keys added since it was written set to their defaults (a new option's
    default computes what runs before it computed). A stored config that does not parse, one with a key
    since removed, is compared as it is, and so refused."""
    try:
        return to_dict(from_dict(cls, stored))
    except (ConfigError, TypeError, ValueError):
        return stored


METRIC_FIELDS = [
    "phase", "episode", "env_steps", "updates", "seed", "train_success", "return", "length", "eps",
    "loss", "loss_td", "loss_qstar", "loss_ce", "loss_sdqfd", "loss_stage", "q_mean",
    "eval_success", "eval_episodes", "valid_success", "expert_queries", "wall_s",
]  # fmt: skip
KEEP_CHECKPOINTS = 2


@dataclass
class TrainerState:
    """The counters a checkpoint holds (``state.json``'s ``trainer``)."""

    phase: str = "pretrain"  # pretrain -> online -> done
    pretrain_updates: int = 0
    episode: int = 0  # online episodes finished
    env_steps: int = 0
    updates: int = 0  # all gradient updates (pretrain + online)
    wall_s: float = 0.0
    best_valid: float | None = None  # best success on the selection seeds so far (eval.valid_episodes)
    best_episode: int | None = None  # online episode after which that network was scored
    best_updates: int | None = None  # and the gradient updates it had had
    online_queries: int = 0  # online states whose expert answer training used (collector.expert_queries)


@dataclass
class Checkpoint:
    """Everything a resume restores: the networks (``best`` only with selection, ``ema`` only with a
    moving average, from the online phase on), the optimizer and the random states, the counters, and
    the buffer when the run saves it."""

    state: TrainerState
    network: PixelQNetwork
    optimizer: dict
    torch_rng: torch.Tensor
    numpy_rng: dict
    augment_rng: dict
    target: PixelQNetwork | None = None
    best: PixelQNetwork | None = None
    ema: PixelQNetwork | None = None
    buffer: dict[str, np.ndarray] | None = None
    facts: dict = field(default_factory=dict)  # task, env, run: what the networks' config.json say


class RunDir:
    def __init__(self, root: str | Path):
        self.root = Path(root)

    @contextmanager
    def lock(self) -> Iterator[None]:
        """Exclusive while training: two processes in one run folder would interleave metrics and
        checkpoints (a sweep restarted beside its own orphaned runs did). A new folder that a failed
        start (a missing dataset, say) leaves with nothing but its config is removed again, so the same
        command works once the input is fixed."""
        created = not self.root.exists()
        self.root.mkdir(parents=True, exist_ok=True)
        path = self.root / ".lock"
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                pid = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
                raise PixeldsError(
                    f"another pixelds process (pid {pid}) is training in {self.root}; wait for it or stop it"
                ) from None
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode())
            try:
                yield
            except BaseException:
                if created and {q.name for q in self.root.iterdir()} <= {".lock", "config.yaml"}:
                    shutil.rmtree(self.root, ignore_errors=True)
                raise
        finally:
            os.close(fd)

    @property
    def config_path(self) -> Path:
        return self.root / "config.yaml"

    @property
    def metrics_path(self) -> Path:
        return self.root / "metrics.csv"

    @property
    def checkpoints(self) -> Path:
        return self.root / "checkpoints"

    def belongs_to(self, config: TrainConfig) -> bool:
        """Whether the stored config.yaml is ``config``, ``EXECUTION_KEYS`` aside (False without one)."""
        if not self.config_path.is_file():
            return False
        stored = _with_defaults(type(config), yaml.safe_load(self.config_path.read_text()))
        resolved = yaml.safe_load(yaml.safe_dump(to_dict(config), sort_keys=False))
        return _identity(stored) == _identity(resolved)

    def prepare(self, config: TrainConfig, resume: bool) -> None:
        """Create the folder for ``config``, or check that it belongs to it when resuming."""
        if self.config_path.is_file():
            if not resume:
                raise PixeldsError(f"run folder {self.root} already exists; pass --resume or choose another")
            if not self.belongs_to(config):
                raise PixeldsError(f"run folder {self.root} belongs to another config; choose another folder")
            # The recipe's run name now, and what the checkpoints from here on hold.
            self._update_stored(name=config.name, save_buffer=config.save_buffer)
            return
        if self.root.exists() and any(q.name != ".lock" for q in self.root.iterdir()):
            raise PixeldsError(f"{self.root} is not empty and is not a pixelds run folder")
        self.root.mkdir(parents=True, exist_ok=True)
        write_text_atomic(self.config_path, yaml.safe_dump(to_dict(config), sort_keys=False))

    def relabel(self, name: str) -> bool:
        """Give the stored config the recipe's run name (a variant or recipe renamed since), so that
        plots label and group the run as its recipe does now. Returns whether it changed."""
        return self._update_stored(name=name)

    def _update_stored(self, **keys: Any) -> bool:
        """Set execution keys of the stored config; whether any changed."""
        stored = yaml.safe_load(self.config_path.read_text())
        if all(stored.get(k) == v for k, v in keys.items()):
            return False
        stored.update(keys)
        write_text_atomic(self.config_path, yaml.safe_dump(stored, sort_keys=False))
        return True

    # ------------------------------------------------------------------ metrics
    def append_metrics(self, row: dict) -> None:
        new = not self.metrics_path.exists()
        # A file begun by an older release keeps its own columns, so its rows stay aligned.
        fields = METRIC_FIELDS if new else self.metrics_path.open().readline().strip().split(",")
        with open(self.metrics_path, "a", newline="") as f:
            w = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore")
            if new:
                w.writeheader()
            w.writerow({k: _fmt(row.get(k)) for k in fields})

    def read_metrics(self) -> list[dict]:
        if not self.metrics_path.exists():
            return []
        with open(self.metrics_path, newline="") as f:
            return list(csv.DictReader(f))

    def reset_metrics(self) -> None:
        """Drop every row (a resumed run without a checkpoint starts over)."""
        if self.metrics_path.exists():
            self.truncate_metrics(-1, -1)

    def truncate_metrics(self, updates: int, episode: int) -> None:
        """Drop rows logged after a checkpoint (they will be logged again by the resumed run)."""
        rows = [
            r for r in self.read_metrics() if int(r["updates"]) <= updates and int(r["episode"]) <= episode
        ]
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=METRIC_FIELDS)
        w.writeheader()
        w.writerows(rows)
        write_text_atomic(self.metrics_path, buf.getvalue())

    # ------------------------------------------------------------------ checkpoints
    def latest_checkpoint(self, require: tuple[str, ...] = ("network",)) -> Path | None:
        """The newest checkpoint whose files all read (None if there is none yet).

        A damaged one (a truncated or missing file, after a full disk or a copy cut short) is passed
        over for the one before it, with one line on stderr; ``require`` names the network folders the
        caller cannot do without. When checkpoints exist but none is intact, that is an error.
        """
        candidates = self._checkpoint_folders()
        skipped: list[str] = []
        for folder in candidates:
            problem = checkpoint_problem(folder, require)
            if problem is None:
                if skipped:
                    note(f"{self.root}: {'; '.join(skipped)}; using {folder.name}")
                return folder
            skipped.append(f"checkpoint {folder.name} is damaged ({problem})")
        if skipped:
            raise PixeldsError(
                f"{self.root}: no intact checkpoint ({'; '.join(skipped)}); "
                "move checkpoints/ away to start over"
            )
        return None

    def _checkpoint_folders(self) -> list[Path]:
        """Complete checkpoint folders, newest first (their names count updates and episodes, and a
        folder is only named so once written whole: a kill before LATEST moved on leaves the newer one)."""
        if not self.checkpoints.is_dir():
            return []
        done = (p for p in self.checkpoints.iterdir() if p.is_dir() and p.name.startswith("ckpt-"))
        return sorted(done, reverse=True)

    def write_checkpoint(self, ckpt: Checkpoint) -> Path:
        """``ckpt`` as ``checkpoints/ckpt-<updates>-<episode>`` (written whole or not at all)."""
        import numpy as np
        import torch

        from pixelds.learning.networks import save_network

        def write(folder: Path) -> None:
            for part in NETWORK_PARTS:
                net = getattr(ckpt, part)
                if net is not None:
                    save_network(net, folder / part, **ckpt.facts)
            torch.save({"optimizer": ckpt.optimizer, "torch_rng": ckpt.torch_rng}, folder / "optim.pt")
            meta = {
                "trainer": asdict(ckpt.state),
                "numpy_rng": ckpt.numpy_rng,
                "augment_rng": ckpt.augment_rng,
            }
            (folder / "state.json").write_text(json.dumps(meta, indent=2))
            if ckpt.buffer is not None:
                np.savez_compressed(folder / "buffer.npz", **ckpt.buffer)  # flat depth maps: ~70x smaller

        s = ckpt.state
        return self.save_checkpoint(f"ckpt-{s.updates:09d}-{s.episode:07d}", write)

    def restore_checkpoint(
        self, network: PixelQNetwork, target: PixelQNetwork | None, ema: PixelQNetwork | None = None
    ) -> Checkpoint | None:
        """The newest intact checkpoint, its weights loaded into ``network``, ``target`` and ``ema`` in
        place (None when there is none; ``Checkpoint.ema`` is None where it holds no average). Damaged
        newer ones are set aside."""
        import copy

        import numpy as np
        import torch

        from pixelds.learning.networks import load_weights

        folder = self.latest_checkpoint(("network", "target") if target is not None else ("network",))
        if folder is None:
            return None
        self.set_aside_after(folder)
        load_weights(network, folder / "network")
        if target is not None:
            load_weights(target, folder / "target")
        best = None
        if (folder / "best").exists():
            best = load_weights(copy.deepcopy(network), folder / "best").eval()
        if ema is not None and (folder / "ema").exists():
            load_weights(ema, folder / "ema")
        else:
            ema = None
        blob = torch.load(folder / "optim.pt", weights_only=False)
        meta = json.loads((folder / "state.json").read_text())
        buffer = None
        if (folder / "buffer.npz").is_file():
            with np.load(folder / "buffer.npz") as z:
                buffer = {k: z[k] for k in z.files}
        return Checkpoint(
            TrainerState(**meta["trainer"]), network, blob["optimizer"], blob["torch_rng"], meta["numpy_rng"],
            meta["augment_rng"], target=target, best=best, ema=ema, buffer=buffer,
        )  # fmt: skip

    def set_aside_after(self, checkpoint: Path) -> None:
        """Move the checkpoints newer than ``checkpoint`` (damaged ones a resume passed over) to
        ``checkpoints/damaged/``, so that new checkpoints never compete with them."""
        for folder in self._checkpoint_folders():
            if folder.name > checkpoint.name:
                aside = self.checkpoints / "damaged" / folder.name
                aside.parent.mkdir(exist_ok=True)
                shutil.rmtree(aside, ignore_errors=True)
                os.replace(folder, aside)

    def save_checkpoint(self, name: str, write: Callable[[Path], None]) -> Path:
        """``write(folder)`` fills a temporary folder that then becomes ``checkpoints/name``."""
        final = _write_folder(self.checkpoints / name, write)
        write_text_atomic(self.checkpoints / "LATEST", name + "\n")
        done = sorted(p for p in self.checkpoints.iterdir() if p.is_dir() and p.name.startswith("ckpt-"))
        for old in done[:-KEEP_CHECKPOINTS]:
            if old != final:
                shutil.rmtree(old, ignore_errors=True)
        for stale in self.checkpoints.glob(".tmp-*"):
            shutil.rmtree(stale, ignore_errors=True)
        return final

    def keep_curve_network(self, net: PixelQNetwork, updates: int, episode: int, facts: dict) -> Path:
        """``net``, the network a curve point scored, as ``curve/ckpt-<updates>-<episode>/`` (written whole
        or not at all; a resume that scores the point again replaces it)."""
        from pixelds.learning.networks import save_network

        folder = self.root / "curve" / f"ckpt-{updates:09d}-{episode:07d}"
        return _write_folder(folder, lambda tmp: save_network(net, tmp, **facts))

    def write_json(self, name: str, obj: Any) -> Path:
        path = self.root / name
        write_text_atomic(path, json.dumps(obj, indent=2) + "\n")
        return path


def _write_folder(final: Path, write: Callable[[Path], None]) -> Path:
    """``write(tmp)`` fills a fresh ``.tmp-`` sibling that then replaces ``final``, so a kill never leaves
    a half-written folder under the final name."""
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = final.parent / f".tmp-{final.name}"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    write(tmp)
    shutil.rmtree(final, ignore_errors=True)
    os.replace(tmp, final)
    return final


def find_network(path: str | Path, warn: bool = True) -> Path:
    """The network folder inside a run, a checkpoint, or the folder itself.

    For a run it is the network the run reports: the one its ``eval_info.json`` names (``network``:
    ``best`` on the selection seeds, ``ema`` the moving average, or ``last``) in its latest checkpoint;
    before the final evaluation, the best so far where selection keeps one, else the average where there
    is one (a checkpoint folder likewise). ``CHECKPOINT/network`` names the trained weights. With
    ``warn``, one line on stderr when the checkpoint used is not the one ``eval_info.json`` scored.
    """
    path = Path(path)
    is_run = (path / "config.yaml").is_file()  # a run's own config.json is its LeRobot policy copy
    if not is_run and (path / "config.json").is_file() and (path / "model.safetensors").is_file():
        return path
    if (path / "network/config.json").is_file():  # a checkpoint folder
        return path / _reported_part(path)
    latest = RunDir(path).latest_checkpoint()
    if latest is None:
        raise ValueError(f"{path}: no network checkpoint here (expected config.json + model.safetensors)")
    info = json.loads((path / "eval_info.json").read_text()) if (path / "eval_info.json").is_file() else {}
    scored = Path(info["checkpoint"]) if info.get("checkpoint") else None  # none without a final evaluation
    if warn and scored is not None and latest.name not in (scored.name, scored.parent.name):
        note(f"{path}: {latest.name} is not the checkpoint eval_info.json scored ({scored}); using it")
    return latest / _reported_part(latest, info.get("network"))


def _reported_part(checkpoint: Path, reported: str | None = None) -> str:
    """The folder in ``checkpoint`` of the network ``reported`` (eval_info.json's ``network``), or where
    none is named, of the best one it holds: ``best``, then ``ema``, then ``network``."""
    held = [p for p in ("best", "ema") if (checkpoint / p / "config.json").is_file()]
    if reported is not None:
        return reported if reported in held else "network"  # "last" is the trained weights
    return held[0] if held else "network"


def checkpoint_problem(folder: Path, require: tuple[str, ...] = ("network",)) -> str | None:
    """Why ``folder`` cannot be resumed from or evaluated (one phrase), or None when every file reads.

    Reads what a truncation breaks: JSON in full, the safetensors header (it must cover the whole
    file), the zip directory of ``optim.pt`` and ``buffer.npz``; the weights themselves are not loaded.
    """
    import zipfile

    from safetensors import safe_open

    try:
        json.loads((folder / "state.json").read_text())
    except FileNotFoundError:
        return "state.json is missing"
    except (OSError, ValueError) as exc:
        return f"state.json: {_first_line(exc)}"
    for part in NETWORK_PARTS:
        sub = folder / part
        if part not in require and not sub.exists():
            continue
        for name in ("config.json", "model.safetensors"):
            if not (sub / name).is_file():
                return f"{part}/{name} is missing"
        try:
            json.loads((sub / "config.json").read_text())
            with safe_open(str(sub / "model.safetensors"), "pt") as f:
                f.keys()
        except Exception as exc:  # safetensors raises its own error type
            return f"{part}: {_first_line(exc)}"
    for name, needed in (("optim.pt", True), ("buffer.npz", False)):
        path = folder / name
        if not path.is_file():
            if needed:
                return f"{name} is missing"
            continue
        try:
            zipfile.ZipFile(path).close()  # torch.save writes a zip archive too
        except (OSError, zipfile.BadZipFile) as exc:
            return f"{name}: {_first_line(exc)}"
    return None


def note(message: str) -> None:
    """One line on stderr about something the run worked around."""
    print(f"pixelds: {message}", file=sys.stderr, flush=True)


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _fmt(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)
