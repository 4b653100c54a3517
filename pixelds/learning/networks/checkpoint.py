"""Checkpoint folders: ``model.safetensors`` (weights) + ``config.json`` (what the weights are).

A checkpoint must say what it is, so loading never guesses: ``config.json`` holds a format tag and
version, the architecture and the full :class:`NetworkConfig`. Version 1 configs (one flat config for
every architecture, the equivariant U-Net's activations as switches) are read into the current classes
so that an old network computes what it computed when saved. Every way a checkpoint can fail to fit
(missing files, unknown format, another architecture than expected, missing/unexpected/mis-shaped
tensors) raises a one-line ``ValueError`` that says which.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import torch
from safetensors.torch import load_file, save_file

from .base import PixelQNetwork
from .config import CONFIG_CLASSES, NetworkConfig
from .factory import build_network

FORMAT = "pixelds.qnetwork"
FORMAT_VERSION = 2
WEIGHTS_FILE = "model.safetensors"
CONFIG_FILE = "config.json"


def save_network(net: PixelQNetwork, path: str | Path, extra: dict[str, Any] | None = None) -> Path:
    """Write ``net`` to the folder ``path`` (created if needed); ``extra`` is stored in config.json."""
    folder = Path(path)
    folder.mkdir(parents=True, exist_ok=True)
    save_weights(net, folder / WEIGHTS_FILE)
    (folder / CONFIG_FILE).write_text(json.dumps(network_meta(net, extra), indent=2) + "\n")
    return folder


def save_weights(net: PixelQNetwork, file: str | Path) -> None:
    """``net``'s tensors (on the CPU) as safetensors, tagged with the format and architecture."""
    state = {k: v.detach().to("cpu").contiguous() for k, v in net.state_dict().items()}
    save_file(state, str(file), metadata={"format": FORMAT, "arch": net.config.arch})


def network_meta(net: PixelQNetwork, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """What config.json says about ``net``: format tag and version, architecture, full config."""
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "arch": net.config.arch,
        "config": net.config.to_dict(),
        "num_parameters": net.num_parameters(),
        "torch_version": torch.__version__,
        "extra": extra or {},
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
    version = meta.get("format_version")
    if version not in (1, FORMAT_VERSION):
        raise ValueError(f"{cfg_path}: format_version {version!r}, this pixelds reads 1 and {FORMAT_VERSION}")
    try:
        data = meta.get("config")
        config = NetworkConfig.from_dict(
            pin_saved_defaults(upgrade_v1_config(data) if version == 1 else data)
        )
    except ValueError as err:
        raise ValueError(f"{cfg_path}: {err}") from None
    if meta.get("arch") != config.arch:
        raise ValueError(
            f"{cfg_path}: 'arch' {meta.get('arch')!r} disagrees with config arch {config.arch!r}"
        )
    return config


# Fields added to a network config after networks were saved without them, with the value they had then:
# a saved network keeps computing what it computed if the default changes.
SAVED_BEFORE = {"equi_unet": {"leak": 0.01}}


def pin_saved_defaults(data: Any) -> Any:
    """A saved network config (checkpoint, Hub config.json or run folder) with missing fields pinned."""
    if not isinstance(data, dict):
        return data
    return {**SAVED_BEFORE.get(data.get("arch"), {}), **data}


def upgrade_v1_config(data: Any) -> dict[str, Any]:
    """A format-1 network config as the current config of the same network.

    Format 1 stored every architecture's fields in one flat config; the ones another architecture has
    had no effect and are dropped. The equivariant U-Net's ``film_after_relu`` / ``leaky_relu`` pair is
    either the format-2 design at slope 0.01 (True, 0.01; ``leak`` 0.01) or the original one (False, 0:
    ``v1_activations``);
    ``head_scale`` only scaled the initial weights, so the saved weights already hold it.
    """
    if not isinstance(data, dict) or not isinstance(data.get("arch"), str):
        raise ValueError("format 1 config must be a mapping with an 'arch'")
    data = dict(data)
    film_after = data.pop("film_after_relu", False)
    leak = data.pop("leaky_relu", 0.0)
    data.pop("head_scale", None)
    if data.pop("context_cnn", 0):
        raise ValueError(
            "this checkpoint needs network.context_cnn (a scene CNN in the context), now removed"
        )
    if data["arch"] == "equi_unet":
        if (film_after, leak) not in ((True, 0.01), (False, 0.0)):
            raise ValueError(
                f"film_after_relu={film_after} with leaky_relu={leak} was an ablation that is no longer "
                "supported (supported: true with 0.01, or false with 0)"
            )
        data["v1_activations"] = not film_after
    cls = CONFIG_CLASSES.get(data["arch"])
    if cls is None:
        return data  # from_dict names the unknown architecture
    known = {f.name for f in dataclasses.fields(cls)}
    return {k: v for k, v in data.items() if k in known}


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
    saved, own_v1 = getattr(config, "v1_activations", False), getattr(net.config, "v1_activations", False)
    if saved != own_v1:
        raise ValueError(
            f"{folder}: the checkpoint's network {'uses' if saved else 'does not use'} format-1 activations "
            f"and this one {'does' if own_v1 else 'does not'}: the same weights would compute another "
            f"function (set network.v1_activations: {str(saved).lower()})"
        )
    saved_leak, own_leak = getattr(config, "leak", None), getattr(net.config, "leak", None)
    if not saved and saved_leak != own_leak:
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
