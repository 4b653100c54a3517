"""A pixelds network as a LeRobot policy config (type ``pixelds``).

One ``config.json`` serves both readers: LeRobot's ``PreTrainedConfig.from_pretrained`` parses it into
:class:`PixeldsConfig` (its ``type`` picks the class, every other key is a field), and pixelds'
checkpoint reader takes the ``format`` / ``format_version`` / ``arch`` / ``config`` keys and ignores the
rest. So a published policy folder is at once a pixelds network folder and a LeRobot policy folder.
LeRobot finds the class by its module and class names (``configuration_pixelds.PixeldsConfig`` ->
``modeling_pixelds.PixeldsPolicy``) once this module is imported.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from lerobot.configs.policies import PreTrainedConfig
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.optim.optimizers import AdamConfig

from pixelds.data.features import DEPTH_MAPS
from pixelds.learning.networks.checkpoint import FORMAT, FORMAT_VERSION, config_from_meta
from pixelds.learning.networks.config import NetworkConfig

# The dataset features the network reads and the action it writes, under LeRobot's names: the
# pictures are the depth-map images a dataset stores (pixelds/data/features.py).
DEPTH, IN_HAND = DEPTH_MAPS["observation.depth"], DEPTH_MAPS["observation.in_hand"]
STATE, ACTION, EXPERT_ACTION = "observation.state", "action", "action_expert"


@PreTrainedConfig.register_subclass("pixelds")
@dataclass
class PixeldsConfig(PreTrainedConfig):
    device: str | None = "cpu"
    format: str = FORMAT
    format_version: int = FORMAT_VERSION
    arch: str = "equi_unet"
    config: dict[str, Any] = field(default_factory=dict)  # the NetworkConfig, as in a pixelds checkpoint
    num_parameters: int = 0
    torch_version: str = ""
    task: str | None = None  # the task the network was trained on
    env: dict[str, Any] = field(default_factory=dict)  # its env options, the action space included
    run: str | None = None
    lr: float = 1e-3  # only for LeRobot's optimizer preset

    @classmethod
    def from_meta(cls, meta: dict[str, Any]) -> PixeldsConfig:
        """The config of a network from its pixelds ``config.json`` contents (``network_meta``)."""
        net_cfg = NetworkConfig.from_dict(meta["config"])
        p, s = net_cfg.pixels, net_cfg.in_hand_size
        return cls(
            arch=meta["arch"],
            config=meta["config"],
            num_parameters=int(meta.get("num_parameters", 0)),
            torch_version=str(meta.get("torch_version", "")),
            task=meta.get("task"),
            env=dict(meta.get("env") or {}),
            run=meta.get("run"),
            input_features={
                DEPTH: PolicyFeature(type=FeatureType.VISUAL, shape=(1, p, p)),
                IN_HAND: PolicyFeature(type=FeatureType.VISUAL, shape=(1, s, s)),
                STATE: PolicyFeature(type=FeatureType.STATE, shape=(1,)),
            },
            output_features={ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(3,))},
        )

    def fill_from_features(self, dataset: dict | None = None) -> None:
        """A fresh policy's network: ``arch`` with its defaults, sized by the input pictures (LeRobot
        sets ``input_features`` from the dataset before it builds the policy); the task and env options
        from ``dataset`` (``{"task", "env"}`` of a pixelds dataset) where the config names none."""
        from pixelds.learning.networks.config import network_config

        have = self.input_features or {}
        if DEPTH not in have or IN_HAND not in have:
            raise ValueError(f"pixelds policy: a fresh policy needs the input features {DEPTH} and {IN_HAND}")
        net = network_config(self.arch, pixels=have[DEPTH].shape[-1], in_hand_size=have[IN_HAND].shape[-1])
        self.config = net.to_dict()
        dataset = dataset or {}
        self.task = self.task or dataset.get("task")
        self.env = {**(dataset.get("env") or {}), **self.env, **net.action_space.as_dict()}
        self.num_parameters = 0

    def network_config(self) -> NetworkConfig:
        if self.format != FORMAT:
            raise ValueError(f"config.json: {self.format!r} is not a pixelds network")
        meta = {"format_version": self.format_version, "arch": self.arch, "config": self.config}
        try:
            return config_from_meta(meta)
        except ValueError as err:
            raise ValueError(f"config.json: {err}") from None

    @property
    def observation_delta_indices(self) -> None:
        return None  # one frame in, no history

    @property
    def action_delta_indices(self) -> None:
        return None  # one action out, no chunk

    @property
    def reward_delta_indices(self) -> None:
        return None

    def get_optimizer_preset(self) -> AdamConfig:
        return AdamConfig(lr=self.lr)

    def get_scheduler_preset(self) -> None:
        return None

    def validate_features(self) -> None:
        have = self.input_features or {}
        missing = [k for k in (DEPTH, IN_HAND, STATE) if k not in have]
        if missing:
            raise ValueError(f"pixelds policy: input features {missing} are missing")
