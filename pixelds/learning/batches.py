"""Training batches: sampled from the replay buffer, then re-laid out and moved by a fresh SE(2)
transform as the recipe asks; and the SE(2) copies stored beside an episode. One random stream serves
all of it, its own, so augmentation never shifts the draws of exploration or sampling."""

from __future__ import annotations

import numpy as np
import torch

from pixelds.env.config import EnvConfig
from pixelds.learning.algorithms import TensorBatch
from pixelds.learning.augment import Episode, augment_batch, se2_copies
from pixelds.learning.buffer import Batch, ReplayBuffer
from pixelds.learning.config import AugmentSection, UpdateSettings
from pixelds.learning.relayout import relayout_batch


class Augmenter:
    def __init__(self, augment: AugmentSection, env: EnvConfig, seed: int):
        self.cfg, self.env = augment, env
        self.rng = np.random.default_rng([seed, 0xA6])

    def copies(self, episode: Episode) -> list[Episode]:
        """``augment.copies`` transformed copies of ``episode`` to store beside it."""
        if self.cfg.copies <= 0:
            return []
        return se2_copies(
            episode, self.cfg.copies, self.env.action_space, self.rng, max_shift=self.cfg.max_shift
        )

    def transform(self, batch: Batch, online: bool) -> Batch:
        """``batch`` with pick (and place) transitions re-laid out and every transition moved, where asked."""
        aug = self.cfg
        if aug.relayout > 0:
            res = self.env.workspace_size / self.env.pixels
            batch, _ = relayout_batch(
                batch, res, self.env.num_rotations, self.rng, aug.relayout, places=aug.relayout_places
            )
        if aug.per_batch or (online and aug.per_batch_online):
            batch, _ = augment_batch(batch, self.env.action_space, self.rng, aug.max_shift)
        return batch


def sample_batch(
    buffer: ReplayBuffer, augmenter: Augmenter, s: UpdateSettings, online: bool, device: torch.device
) -> tuple[Batch, TensorBatch]:
    """A batch for one update: the sampled transitions (their buffer indices, for priorities) and the
    augmented tensors the loss sees."""
    batch = buffer.sample(s.batch_size, expert_fraction=s.expert_fraction)
    return batch, TensorBatch.from_numpy(augmenter.transform(batch, online), device)
