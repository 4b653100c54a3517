"""The checks of :func:`pixelds.data.validation.validate` that read the frames themselves.

``frames``, ``tau_star``, ``split`` and ``digest`` (see :mod:`pixelds.data.validation`) check the frame
conventions, the optimal steps-to-go, the seed split and the content digests. They build on what the
``counts`` check of :mod:`pixelds.data.validation.meta` put in the shared context: the small columns of
all rows and their per-episode layout, so the per-episode checks are vectorised numpy over every row
at once; only ``digest`` streams the heightmaps again, one record batch at a time.
"""

from __future__ import annotations

import numpy as np

from pixelds.data.features import NO_ACTION, episode_digest
from pixelds.data.reading import iter_episode_frames
from pixelds.data.spec import combined_digest
from pixelds.data.validation.report import (
    Check,
    _Context,
    _examples,
    _field,
    _Problems,
    _skip,
    _str_list,
    _typed_list,
)
from pixelds.env.seeds import EVAL_SEED_START, VALID_MODULUS, VALID_REMAINDER


def _per_episode(ctx: _Context, name: str) -> np.ndarray:
    """Column ``name`` in episode-sorted row order."""
    assert ctx.small is not None and ctx.order is not None
    return ctx.small[name][ctx.order]


def _bad_episodes(ctx: _Context, bad_rows: np.ndarray) -> np.ndarray:
    assert ctx.small is not None
    return np.unique(_per_episode(ctx, "episode_index")[bad_rows])


def _frame_layout(ctx: _Context) -> tuple[np.ndarray, np.ndarray]:
    """Per row (episode-sorted): its position in its episode, and that episode's length."""
    assert ctx.starts is not None and ctx.lengths is not None
    n = int(ctx.lengths.sum())
    return np.arange(n) - np.repeat(ctx.starts, ctx.lengths), np.repeat(ctx.lengths, ctx.lengths)


def _check_frames(ctx: _Context) -> Check:
    if ctx.small is None:
        return _skip("frames", ctx.data_error or "the data could not be read (see counts)")
    p = _Problems()
    pos, length = _frame_layout(ctx)
    is_last = _per_episode(ctx, "is_last")[:, 0]
    final = pos == length - 1
    bad = is_last != final
    if np.any(bad):
        eps = _bad_episodes(ctx, bad)
        p.add(f"{len(eps)} episodes do not have exactly one is_last frame at their end: {_examples(eps)}")
    action = _per_episode(ctx, "action")
    no_action = np.all(action == np.asarray(NO_ACTION), axis=1)
    bad = (is_last & ~no_action) | (~is_last & np.any(action < 0, axis=1))
    if np.any(bad):
        eps = _bad_episodes(ctx, bad)
        p.add(
            f"action is not -1s exactly on is_last frames: {int(bad.sum())} frames in {len(eps)} episodes "
            f"({_examples(eps)})"
        )
    done = _per_episode(ctx, "next.done")[:, 0]
    bad = done != (pos >= length - 2)
    if np.any(bad):
        eps = _bad_episodes(ctx, bad)
        p.add(
            f"next.done is not True exactly on the last action frame (and is_last) in {len(eps)} episodes: "
            f"{_examples(eps)}"
        )
    terminal = _per_episode(ctx, "is_terminal")[:, 0]
    bad = terminal & ~final
    if np.any(bad):
        eps = _bad_episodes(ctx, bad)
        p.add(f"is_terminal set before the last frame in {len(eps)} episodes: {_examples(eps)}")
    seed = _per_episode(ctx, "episode_seed")[:, 0]
    first_seed = seed[ctx.starts]
    bad = seed != np.repeat(first_seed, ctx.lengths)
    if np.any(bad):
        eps = _bad_episodes(ctx, bad)
        p.add(f"episode_seed changes within {len(eps)} episodes: {_examples(eps)}")
    kept = _typed_list(ctx.meta, "seeds", "kept")
    if kept is None:
        p.add("pixelds.json has no seeds.kept list of integers to compare episode_seed with")
    else:
        kept_arr = np.asarray(kept, dtype=np.int64)
        assert ctx.episodes is not None
        mismatched = [
            int(e)
            for e, s in zip(ctx.episodes, first_seed, strict=True)
            if not (0 <= e < len(kept_arr)) or kept_arr[e] != s
        ]
        if mismatched:
            p.add(
                f"episode_seed differs from pixelds.json seeds.kept[i] for {len(mismatched)} episodes: "
                f"{_examples(mismatched)}"
            )
        values, counts = np.unique(kept_arr, return_counts=True)
        if np.any(counts > 1):
            p.add(f"seeds.kept has repeated seeds: {_examples(values[counts > 1])}")
        out_of_range = kept_arr[(kept_arr < 0) | (kept_arr >= EVAL_SEED_START)]
        if len(out_of_range):
            p.add(
                f"{len(out_of_range)} seeds outside the dataset range [0, {EVAL_SEED_START:,}) "
                f"(evaluation seeds must never be trained on): {_examples(out_of_range)}"
            )
    values, counts = np.unique(first_seed, return_counts=True)
    if np.any(counts > 1):
        p.add(f"episodes in the data share a seed: {_examples(values[counts > 1])}")
    if np.any((first_seed < 0) | (first_seed >= EVAL_SEED_START)):
        p.add(f"episodes in the data use seeds outside [0, {EVAL_SEED_START:,})")
    n_ep = len(ctx.lengths) if ctx.lengths is not None else 0
    return p.check(
        "frames", f"{n_ep} episodes follow the frame conventions; seeds unique and < {EVAL_SEED_START:,}"
    )


def _check_tau_star(ctx: _Context) -> Check:
    if ctx.small is None:
        return _skip("tau_star", ctx.data_error or "the data could not be read (see counts)")
    p = _Problems()
    pos, length = _frame_layout(ctx)
    tau = _per_episode(ctx, "tau_star")[:, 0]
    success = _per_episode(ctx, "next.success")[:, 0]
    bad = tau < -1
    if np.any(bad):
        eps = _bad_episodes(ctx, bad)
        p.add(f"tau_star < -1 on {int(bad.sum())} frames in {len(eps)} episodes: {_examples(eps)}")
    final_rows = ctx.starts + ctx.lengths - 1
    successful = success[final_rows]
    in_success = np.repeat(successful, ctx.lengths)
    bad = in_success & (tau != length - 1 - pos)
    if np.any(bad):
        eps = _bad_episodes(ctx, bad)
        p.add(
            f"tau_star does not count down by 1 to 0 at the last frame in {len(eps)} of "
            f"{int(successful.sum())} successful episodes ({int(bad.sum())} frames): {_examples(eps)}"
        )
    prev_success = np.zeros_like(success)
    prev_success[1:] = success[:-1]
    bad = (pos >= 1) & ((tau == 0) != prev_success)
    if np.any(bad):
        eps = _bad_episodes(ctx, bad)
        p.add(
            f"tau_star == 0 does not coincide with next.success of the previous frame on {int(bad.sum())} "
            f"frames in {len(eps)} episodes: {_examples(eps)}"
        )
    return p.check(
        "tau_star",
        f"tau_star consistent on {int(ctx.lengths.sum())} frames "
        f"({int(successful.sum())} successful episodes)",
    )


def _check_split(ctx: _Context) -> Check:
    if ctx.meta is None:
        return _skip("split", "meta/pixelds.json is unreadable or of another format (see structure)")
    p = _Problems()
    kept = _typed_list(ctx.meta, "seeds", "kept")
    if kept is None:
        return Check("split", False, "pixelds.json has no seeds.kept list of integers")
    modulus = _field(ctx.meta, "split", "valid_modulus")
    remainder = _field(ctx.meta, "split", "valid_remainder")
    if (modulus, remainder) != (VALID_MODULUS, VALID_REMAINDER):
        p.add(
            f"recorded split rule seed % {modulus} == {remainder} differs from the project rule "
            f"seed % {VALID_MODULUS} == {VALID_REMAINDER} (the evaluator enforces the latter)"
        )
    train = _typed_list(ctx.meta, "split", "train_episodes")
    valid = _typed_list(ctx.meta, "split", "valid_episodes")
    if train is None or valid is None:
        return Check("split", False, "pixelds.json split lacks train_episodes/valid_episodes integer lists")
    n = len(kept)
    if set(train) & set(valid):
        p.add(f"episodes in both train and valid: {_examples(sorted(set(train) & set(valid)))}")
    if len(set(train)) != len(train) or len(set(valid)) != len(valid):
        p.add("train_episodes or valid_episodes lists an episode twice")
    covered = set(train) | set(valid)
    if covered != set(range(n)):
        missing, extra = sorted(set(range(n)) - covered), sorted(covered - set(range(n)))
        p.add(
            f"split lists do not partition episodes 0..{n - 1} (missing {missing[:5]}, unknown {extra[:5]})"
        )
    want_valid = [i for i, s in enumerate(kept) if s % VALID_MODULUS == VALID_REMAINDER]
    want_train = sorted(set(range(n)) - set(want_valid))
    wrong = sorted((set(valid) ^ set(want_valid)) | (set(train) ^ set(want_train)))
    if wrong:
        p.add(f"{len(wrong)} episodes are listed in the wrong split for their seed: {_examples(wrong)}")
    return p.check(
        "split", f"{len(train)} train / {len(valid)} valid episodes, by seed % {modulus} == {remainder}"
    )


def _check_digest(ctx: _Context) -> Check:
    if ctx.small is None or ctx.shapes is None:
        return _skip("digest", ctx.data_error or "the data could not be read (see counts)")
    if not ctx.grouped:
        return _skip("digest", "episode rows are not contiguous (see counts)")
    recorded = _typed_list(ctx.meta, "digest", "episodes", valid=_str_list)
    if recorded is None:
        return Check("digest", False, "pixelds.json has no digest.episodes list of hex digests")
    p = _Problems()
    computed: dict[int, str] = {}
    try:
        for ep, frames in iter_episode_frames(ctx.data_files, ctx.shapes):
            if ep in computed:
                return Check("digest", False, f"episode {ep} appears in more than one run of rows")
            computed[ep] = episode_digest(frames)
    except Exception as exc:  # a column that cannot be decoded is a finding
        return Check("digest", False, f"cannot read the frames: {type(exc).__name__}: {exc}")
    order = sorted(computed)
    bad = [e for e in order if not (0 <= e < len(recorded)) or recorded[e] != computed[e]]
    if bad:
        p.add(f"{len(bad)} of {len(order)} episode digests differ from pixelds.json: {_examples(bad)}")
    missing = [i for i in range(len(recorded)) if i not in computed]
    if missing:
        p.add(f"{len(missing)} episodes listed in pixelds.json digests have no data: {_examples(missing)}")
    try:
        recorded_combined = combined_digest(recorded)
    except (TypeError, ValueError):
        recorded_combined = None
        p.add("pixelds.json digest.episodes holds values that are not hex digests")
    value = _field(ctx.meta, "digest", "value")
    if recorded_combined is not None and value != recorded_combined:
        p.add("pixelds.json digest.value is not the combined digest of its digest.episodes")
    ours = combined_digest([computed[e] for e in order])
    if value != ours and not p:
        p.add(f"combined digest {ours[:12]} differs from pixelds.json {str(value)[:12]}")
    return p.check("digest", f"{len(order)} episode digests and the combined digest {ours[:12]} match")
