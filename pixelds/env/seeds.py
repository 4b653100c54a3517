"""Seed ranges: every episode is defined by its seed, and dataset seeds never meet evaluation seeds.

* Dataset (training and validation) seeds: ``0 <= seed < EVAL_SEED_START``.
* Online training episodes start at ``ONLINE_SEED_START`` (a run with seed s adds s * 1,000,000), so
  the learner's own episodes are new scenes rather than replays of a dataset's (datasets start at 0).
* Evaluation seeds: ``EVAL_SEED_START <= seed < SEED_LIMIT``. ``pixelds generate`` refuses them and
  ``pixelds eval`` refuses anything else, so a policy is never scored on an episode it was trained on.
* Selection seeds (``SELECTION_SEED_START`` on, inside the evaluation range, far from the test seeds
  that evaluations start at): a trainer with ``eval.valid_episodes`` scores its networks on them to pick
  the one it reports, so the test seeds stay unseen by that choice.
* Inside a dataset, an episode is in the validation split when ``seed % VALID_MODULUS ==
  VALID_REMAINDER`` (10% of seeds); the rule is written into the dataset's ``meta/pixelds.json`` and
  stays the same however the dataset is extended.
"""

from __future__ import annotations

EVAL_SEED_START = 1_000_000_000
ONLINE_SEED_START = 500_000_000
SEED_LIMIT = 2**31 - 1
SELECTION_SEED_START = 1_500_000_000
VALID_MODULUS = 10
VALID_REMAINDER = 9


def split_of(seed: int, modulus: int = VALID_MODULUS, remainder: int = VALID_REMAINDER) -> str:
    """``"valid"`` or ``"train"`` for a dataset seed."""
    return "valid" if seed % modulus == remainder else "train"


def split_rule() -> dict:
    return {
        "rule": f"episode is in 'valid' when seed % {VALID_MODULUS} == {VALID_REMAINDER}, else 'train'",
        "valid_modulus": VALID_MODULUS,
        "valid_remainder": VALID_REMAINDER,
    }


def seed_ranges() -> dict:
    return {
        "dataset": [0, EVAL_SEED_START],
        "evaluation": [EVAL_SEED_START, SEED_LIMIT],
        "note": "half-open ranges [start, stop); dataset episodes never use evaluation seeds",
    }


def check_dataset_seed_start(seed_start: int, episodes: int) -> None:
    """ValueError unless ``episodes`` episodes from ``seed_start`` stay clear of the evaluation range.

    Failed expert episodes are skipped, so leave room for twice as many seeds as episodes.
    """
    if isinstance(seed_start, bool) or not isinstance(seed_start, int) or seed_start < 0:
        raise ValueError(f"--seed-start must be a non-negative integer, got {seed_start!r}")
    if seed_start + 2 * episodes + 16 > EVAL_SEED_START:
        raise ValueError(
            f"seeds from {seed_start} for {episodes} episodes would reach the evaluation range "
            f"(seeds >= {EVAL_SEED_START:,} are reserved for evaluation); pick a smaller --seed-start"
        )


def check_eval_seed_start(seed_start: int, episodes: int) -> None:
    """ValueError unless ``[seed_start, seed_start + episodes)`` lies in the evaluation range."""
    if isinstance(seed_start, bool) or not isinstance(seed_start, int):
        raise ValueError(f"--seed-start must be an integer, got {seed_start!r}")
    if seed_start < EVAL_SEED_START:
        raise ValueError(
            f"seed {seed_start} is a dataset/training seed; evaluation uses held-out seeds "
            f">= {EVAL_SEED_START:,} (the default --seed-start)"
        )
    if seed_start + episodes > SEED_LIMIT:
        raise ValueError(f"evaluation seeds must stay below {SEED_LIMIT}")
