"""LeRobot processors of the ``pixelds`` policy: nothing is normalised (heights stay in metres, the action
is a pixel index), so the pipelines only batch, move to the device and, for a LeRobot environment,
unpack the observation.

A LeRobot environment hands the policy ``observation.environment_state`` (``preprocess_observation``
takes only ``pixels``, ``environment_state`` and ``agent_pos``; ``pixels`` must be uint8). The pixelds
LeRobot env (:mod:`pixelds.env.lerobot`) packs the float32 heightmap, in-hand image and holding flag into
that vector, which carries them exactly; :class:`UnpackEnvState` turns it back into the dataset's
features, so the network sees in ``lerobot-eval`` the same numbers as in ``pixelds eval``.

LeRobot finds :func:`make_pixelds_pre_post_processors` by name, beside the config class.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch
from lerobot.configs.types import FeatureType, PipelineFeatureType, PolicyFeature
from lerobot.processor import (
    AddBatchDimensionProcessorStep,
    DeviceProcessorStep,
    ObservationProcessorStep,
    PolicyProcessorPipeline,
    ProcessorStepRegistry,
    RenameObservationsProcessorStep,
)
from lerobot.processor.converters import policy_action_to_transition, transition_to_policy_action

from .configuration_pixelds import DEPTH, IN_HAND, STATE, PixeldsConfig

ENV_STATE = "observation.environment_state"
PREPROCESSOR, POSTPROCESSOR = "policy_preprocessor", "policy_postprocessor"  # LeRobot's default names


def pack_env_state(depth, in_hand, holding) -> Any:
    """The environment_state vector of one observation: heightmap, in-hand image, holding flag."""
    import numpy as np

    flag = np.asarray([float(holding)], np.float32)
    return np.concatenate([np.ravel(depth), np.ravel(in_hand), flag]).astype(np.float32, copy=False)


def env_state_size(pixels: int, in_hand_size: int) -> int:
    return pixels * pixels + in_hand_size * in_hand_size + 1


@ProcessorStepRegistry.register("pixelds_unpack_env_state")
@dataclass
class UnpackEnvState(ObservationProcessorStep):
    """``observation.environment_state`` (B, P*P + S*S + 1) -> the depth and in-hand images (B, 1, P, P)
    and (B, 1, S, S) and the holding flag (B, 1), replacing the env's uint8 pictures of the same names.
    Batches without the vector (a dataset's) pass unchanged."""

    pixels: int = 90
    in_hand_size: int = 24

    def observation(self, observation: dict) -> dict:
        if ENV_STATE not in observation:
            return observation
        state = observation.pop(ENV_STATE)
        p, s = self.pixels, self.in_hand_size
        want = env_state_size(p, s)
        if state.shape[-1] != want:
            raise ValueError(
                f"pixelds policy: {ENV_STATE} has {state.shape[-1]} values, the network wants {want} "
                f"({p}x{p} heightmap, {s}x{s} in-hand image, holding): env pixels or in_hand_size differ"
            )
        state = state.reshape(-1, want)
        observation[DEPTH] = state[:, : p * p].reshape(-1, 1, p, p)
        observation[IN_HAND] = state[:, p * p : p * p + s * s].reshape(-1, 1, s, s)
        observation[STATE] = state[:, -1:]
        return observation

    def get_config(self) -> dict[str, Any]:
        return {"pixels": self.pixels, "in_hand_size": self.in_hand_size}

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        obs = dict(features.get(PipelineFeatureType.OBSERVATION, {}))
        if obs.pop(ENV_STATE, None) is not None:
            p, s = self.pixels, self.in_hand_size
            obs[DEPTH] = PolicyFeature(type=FeatureType.VISUAL, shape=(1, p, p))
            obs[IN_HAND] = PolicyFeature(type=FeatureType.VISUAL, shape=(1, s, s))
            obs[STATE] = PolicyFeature(type=FeatureType.STATE, shape=(1,))
        return {**features, PipelineFeatureType.OBSERVATION: obs}


def make_pixelds_pre_post_processors(
    config: PixeldsConfig, dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None
) -> tuple[PolicyProcessorPipeline, PolicyProcessorPipeline]:
    """The policy's input pipeline (rename, batch, unpack a LeRobot env's state, device) and output
    pipeline (back to the CPU). ``dataset_stats`` is accepted and unused: nothing is normalised."""
    net = config.network_config()
    pre = PolicyProcessorPipeline(
        steps=[
            RenameObservationsProcessorStep(rename_map={}),
            AddBatchDimensionProcessorStep(),
            UnpackEnvState(pixels=net.pixels, in_hand_size=net.in_hand_size),
            DeviceProcessorStep(device=config.device or "cpu"),
        ],
        name=PREPROCESSOR,
    )
    post = PolicyProcessorPipeline(
        steps=[DeviceProcessorStep(device="cpu")],
        name=POSTPROCESSOR,
        to_transition=policy_action_to_transition,
        to_output=transition_to_policy_action,
    )
    return pre, post
