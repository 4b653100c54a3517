"""A pixelds network as a LeRobot ``PreTrainedPolicy``: ``PixeldsPolicy.from_pretrained(ID or folder)``
rebuilds it through LeRobot's own loader and ``select_action`` maps a LeRobot observation batch to the
greedy pixel action [row, col, rot].

The weights file is the pixelds one (the network's own tensor names, no ``network.`` prefix), so the
same ``model.safetensors`` loads with :func:`pixelds.learning.networks.load_network` too.
"""

from __future__ import annotations

from pathlib import Path

import torch
from lerobot.policies.pretrained import PreTrainedPolicy
from safetensors.torch import load_file

from pixelds.learning.losses import cross_entropy
from pixelds.learning.networks import argmax_actions, build_network
from pixelds.learning.networks.checkpoint import WEIGHTS_FILE, save_weights

from .configuration_pixelds import ACTION, DEPTH, EXPERT_ACTION, IN_HAND, STATE, PixeldsConfig

MAX_HEIGHT_M = 5.0  # no scene is this tall; a batch above it is in another unit


def _dataset_facts(meta) -> dict:
    """The task and env options in a pixelds dataset's ``meta/pixelds.json`` (LeRobot hands a fresh
    policy the dataset's metadata); empty for another dataset."""
    import json

    path = Path(getattr(meta, "root", "") or "") / "meta/pixelds.json"
    if not path.is_file():
        return {}
    data = json.loads(path.read_text())
    return {"task": data.get("generation", {}).get("task"), "env": data.get("env_config") or {}}


class PixeldsPolicy(PreTrainedPolicy):
    config_class = PixeldsConfig
    name = "pixelds"

    def __init__(self, config: PixeldsConfig, **kwargs):
        super().__init__(config)
        if not config.config:  # a fresh policy (lerobot-train --policy.type=pixelds)
            config.fill_from_features(_dataset_facts(kwargs.get("dataset_meta")))
        self.network = build_network(config.network_config())

    def _inputs(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        def planes(key: str) -> torch.Tensor:  # (B, 1, H, W) depth-map images -> (B, H, W)
            if key not in batch:
                raise KeyError(f"pixelds policy: the batch has no {key!r}")
            x = batch[key]
            if x.dim() != 4 or x.shape[1] != 1:
                raise ValueError(f"pixelds policy: {key} has shape {tuple(x.shape)}, want (B, 1, H, W)")
            if x.numel() and float(x.abs().max()) > MAX_HEIGHT_M:
                raise ValueError(
                    f"pixelds policy: {key} holds heights up to {float(x.abs().max()):g}, more than "
                    f"{MAX_HEIGHT_M} m: millimetres? Open the dataset with depth_output_unit='m' "
                    "(lerobot 0.6+; lerobot-train: --dataset.depth_output_unit=m)"
                )
            return x.squeeze(1).float()

        return planes(DEPTH), planes(IN_HAND), batch[STATE].reshape(-1).float()

    @torch.no_grad()
    def select_action(self, batch: dict[str, torch.Tensor], **kwargs) -> torch.Tensor:
        actions, _ = argmax_actions(self.network.q_all(*self._inputs(batch)))
        return actions

    def predict_action_chunk(self, batch: dict[str, torch.Tensor], **kwargs) -> torch.Tensor:
        return self.select_action(batch).unsqueeze(1)

    def forward(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict]:
        """Behaviour cloning on a batch of dataset frames: cross-entropy of ``action_expert`` (the
        expert's label; ``action`` where a batch has no labels) over the whole Q map. Frames without a
        label (-1s: the goal state, an episode's last frame) do not count."""
        target = batch.get(EXPERT_ACTION, batch[ACTION]).reshape(-1, 3).long()
        labelled = (target >= 0).all(dim=1)
        if not bool(labelled.any()):
            raise ValueError("pixelds policy: no frame in the batch has an expert action")
        q = self.network.q_all(*self._inputs(batch))
        loss = cross_entropy(q[labelled], target[labelled]).mean()
        return loss, {"loss_ce": float(loss.detach()), "labelled": int(labelled.sum())}

    def get_optim_params(self):
        # LeRobot saves the optimiser state with safetensors, which refuses the channels-last layout
        # pixelds keeps conv weights in (and Adam's moments copy it): training under LeRobot uses the
        # default layout. Only lerobot-train asks for these; evaluation keeps pixelds' layout.
        self.network.to(memory_format=torch.contiguous_format)
        return self.network.parameters()

    def reset(self) -> None:
        pass  # no observation history or action queue

    def _save_pretrained(self, save_directory: Path) -> None:
        from .processor_pixelds import make_pixelds_pre_post_processors

        self.config._save_pretrained(save_directory)
        save_weights(self.network, Path(save_directory) / WEIGHTS_FILE)
        # lerobot-eval loads the processors from the policy folder: every saved policy carries them.
        for pipeline in make_pixelds_pre_post_processors(self.config):
            pipeline.save_pretrained(save_directory)

    @classmethod
    def _load_as_safetensor(cls, model, model_file: str, map_location: str, strict: bool):
        model.network.load_state_dict(load_file(model_file), strict=True)  # a missing tensor is an error
        return model.to(map_location)
