"""Checkpoint folders: ``model.safetensors`` (weights) + ``config.json`` (what the weights are).

A checkpoint must say what it is, so loading never guesses: ``config.json`` holds a format tag and
version, the architecture and the full :class:`NetworkConfig`, every field written. It is read as it
is: a config that lacks a field, or a version other than this one, was written by an older pixelds and
is refused with the release that reads it (``OLDER_FORMATS``); a change to what a network config means
bumps ``FORMAT_VERSION``. Every way a checkpoint can fail to fit (missing files, unknown format,
another architecture than expected, missing/unexpected/mis-shaped tensors) raises a one-line
``ValueError`` that says which.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import torch
from safetensors.torch import load_file, save_file

from pixelds.releases import checkout_hint

from .base import PixelQNetwork
from .config import NetworkConfig
from .factory import build_network

FORMAT = "pixelds.qnetwork"
FORMAT_VERSION = 3
# Versions an older pixelds wrote, and the last release that reads them.
OLDER_FORMATS = {1: "0.1.0", 2: "0.1.0"}
WEIGHTS_FILE = "model.safetensors"
CONFIG_FILE = "config.json"


def save_network(
    net: PixelQNetwork,
    path: str | Path,
    task: str | None = None,
    env: dict | None = None,
    run: str | None = None,
) -> Path:
    """Write ``net`` to the folder ``path`` (created if needed), with the task, env options and run it was
    trained in (see :func:`network_meta`)."""
    folder = Path(path)
    folder.mkdir(parents=True, exist_ok=True)
    save_weights(net, folder / WEIGHTS_FILE)
    (folder / CONFIG_FILE).write_text(json.dumps(network_meta(net, task, env, run), indent=2) + "\n")
    return folder


def save_weights(net: PixelQNetwork, file: str | Path) -> None:
    """``net``'s tensors (on the CPU) as safetensors, tagged with the format and architecture."""
    state = {k: v.detach().to("cpu").contiguous() for k, v in net.state_dict().items()}
    save_file(state, str(file), metadata={"format": FORMAT, "arch": net.config.arch})


def network_meta(
    net: PixelQNetwork, task: str | None = None, env: dict | None = None, run: str | None = None
) -> dict[str, Any]:
    """What config.json says about ``net``: format tag and version, architecture, full config, and the
    task and env options it acts in. ``env`` holds the action space too, so that ``pixelds.make(task,
    **env)`` is the environment the network was trained for, with nothing to merge."""
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "arch": net.config.arch,
        "config": net.config.to_dict(),
        "task": task,
        "env": {**(env or {}), **net.config.action_space.as_dict()},
        "run": run,
        "num_parameters": net.num_parameters(),
        "torch_version": torch.__version__,
    }


def read_checkpoint_config(path: str | Path) -> NetworkConfig:
    """The NetworkConfig stored in a checkpoint folder (validated)."""
    folder = Path(path)
    cfg_path = folder / CONFIG_FILE
    if not cfg_path.is_file():
        raise ValueError(f"{folder}: not a network checkpoint (no {CONFIG_FILE})")
    try:
        meta = json.loads(cfg_path.read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"{cfg_path}: invalid JSON ({err})") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise ValueError(f"{cfg_path}: not a {FORMAT} checkpoint")
    try:
        return config_from_meta(meta)
    except ValueError as err:
        raise ValueError(f"{cfg_path}: {err}") from None


def config_from_meta(meta: dict[str, Any]) -> NetworkConfig:
    """The network config a checkpoint's ``config.json`` (or a policy's) describes, read strictly."""
    version = meta.get("format_version")
    if version != FORMAT_VERSION:
        release = OLDER_FORMATS.get(version)
        if release is None:
            raise ValueError(f"format_version {version!r}; this pixelds reads {FORMAT_VERSION}")
        raise ValueError(
            f"checkpoint format {version}, written by pixelds {release} or earlier; this pixelds "
            f"reads format {FORMAT_VERSION} ({checkout_hint(release)} reads format {version})"
        )
    data = meta.get("config")
    config = NetworkConfig.from_dict(data)
    missing = sorted(set(config.to_dict()) - set(data))
    if missing:
        raise ValueError(f"network config lacks {', '.join(missing)}: not written by this pixelds")
    if meta.get("arch") != config.arch:
        raise ValueError(f"'arch' {meta.get('arch')!r} disagrees with config arch {config.arch!r}")
    return config


def load_network(
    path: str | Path, expected_arch: str | None = None, device: torch.device | str = "cpu"
) -> PixelQNetwork:
    """Rebuild the network stored in ``path``; ``expected_arch`` guards against loading the wrong kind."""
    config = read_checkpoint_config(path)
    if expected_arch is not None and config.arch != expected_arch:
        raise ValueError(f"{path}: checkpoint holds architecture {config.arch!r}, expected {expected_arch!r}")
    net = build_network(config)
    load_weights(net, path)
    return net.to(device)


def load_weights(net: PixelQNetwork, path: str | Path) -> PixelQNetwork:
    """Load the weights in ``path`` into an existing ``net`` (any device); arch, keys and shapes must match.

    Fields that do not change the weights (e.g. ``rotation_mode``) may differ between the two configs.
    """
    folder = Path(path)
    config = read_checkpoint_config(folder)
    if config.arch != net.config.arch:
        raise ValueError(
            f"{folder}: checkpoint holds architecture {config.arch!r}, network is {net.config.arch!r}"
        )
    saved_leak, own_leak = getattr(config, "leak", None), getattr(net.config, "leak", None)
    if saved_leak != own_leak:
        raise ValueError(
            f"{folder}: the checkpoint's network has leaky ReLU slope {saved_leak} and this one {own_leak}: "
            f"the same weights would compute another function (set network.leak: {saved_leak})"
        )
    weights = folder / WEIGHTS_FILE
    if not weights.is_file():
        raise ValueError(f"{folder}: missing {WEIGHTS_FILE}")
    try:
        state = load_file(str(weights))
    except Exception as err:  # safetensors raises its own error types for corrupt files
        raise ValueError(f"{weights}: cannot read weights ({err})") from None
    own = net.state_dict()
    missing = sorted(set(own) - set(state))
    unexpected = sorted(set(state) - set(own))
    shapes = [
        f"{k} {tuple(state[k].shape)} vs {tuple(own[k].shape)}"
        for k in sorted(set(own) & set(state))
        if state[k].shape != own[k].shape
    ]
    if missing or unexpected or shapes:
        problems = (("missing", missing), ("unexpected", unexpected), ("shape", shapes))
        parts = [
            f"{len(items)} {name} ({', '.join(items[:2])}{', ...' if len(items) > 2 else ''})"
            for name, items in problems
            if items
        ]
        sizes = f"pixels={config.pixels}, num_rotations={config.num_rotations}"
        raise ValueError(
            f"{folder}: weights ({sizes}) do not fit this {net.config.arch!r} network "
            f"(pixels={net.config.pixels}, num_rotations={net.config.num_rotations}): {'; '.join(parts)}"
        )
    net.load_state_dict(state, strict=True)
    return net
