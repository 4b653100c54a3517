"""Replay buffer: capacity, eviction, permanent expert part, expert fraction, next state by index,
memory per transition, prioritisation, and pre-fill from a generated dataset."""

from __future__ import annotations

import numpy as np
import pytest

from pixelds.env.action_space import ActionSpace
from pixelds.errors import PixeldsError
from pixelds.learning.buffer import ReplayBuffer, from_u16, to_u16

P, S = 16, 6  # small heightmaps for speed
SMALL = ActionSpace(pixels=P, in_hand_size=S)


def _episode(rng, t=3, expert=True, terminal=True, base=0.0):
    depth = (rng.integers(0, 300, size=(t + 1, P, P)) * 1e-4 + base).astype(np.float32)
    in_hand = (rng.integers(0, 300, size=(t + 1, S, S)) * 1e-4).astype(np.float32)
    return dict(
        depth=depth, in_hand=in_hand, holding=np.arange(t + 1) % 2 == 1,
        action=rng.integers(0, P, size=(t, 3)), expert_action=rng.integers(0, P, size=(t + 1, 3)),
        reward=np.r_[np.zeros(t - 1), 1.0].astype(np.float32), tau=np.arange(t, -1, -1),
        terminal=terminal, is_expert=np.full(t, expert),
    )  # fmt: skip


def test_heights_are_exact_to_a_tenth_of_a_millimetre():
    h = np.array([0.0, 0.03, 0.0301, 0.12345], dtype=np.float32)
    assert np.abs(from_u16(to_u16(h)) - h).max() <= 0.5e-4 + 1e-7
    with pytest.raises(ValueError):
        to_u16(np.array([-0.01]))


def test_next_state_is_the_next_slot_not_a_copy():
    rng = np.random.default_rng(0)
    buf = ReplayBuffer(capacity=20, space=SMALL, seed=0)
    ep = _episode(rng, t=3, terminal=False)
    buf.add_episode(**ep)
    assert len(buf) == 3  # 3 transitions; the 4th state is stored but is not a transition
    b = buf.sample(64)
    for k in range(64):
        t = int(np.flatnonzero(np.abs(ep["depth"][:-1] - b.depth[k]).max(axis=(1, 2)) < 1e-6)[0])
        assert np.allclose(b.next_depth[k], ep["depth"][t + 1], atol=1e-4)
        assert b.tau_next[k] == ep["tau"][t + 1]
        assert np.array_equal(b.action[k], ep["action"][t])
    assert buf.depth.base is None and buf.depth.dtype == np.uint16


def test_capacity_and_eviction_invalidate_transitions_whose_next_state_is_gone():
    rng = np.random.default_rng(1)
    buf = ReplayBuffer(capacity=10, space=SMALL, seed=0)
    for _ in range(6):  # 6 episodes x 4 states (non-terminal) = 24 slots through a ring of 10
        buf.add_episode(**_episode(rng, t=3, terminal=False))
    assert len(buf) <= 10 - 1
    b = buf.sample(200)
    # Every sampled transition's next state must be the state stored right after it.
    assert (buf.uid[buf.next_slot[b.index]] == buf.next_uid[b.index]).all()


def test_permanent_expert_part_is_never_evicted_and_fraction_is_respected():
    rng = np.random.default_rng(2)
    buf = ReplayBuffer(capacity=40, space=SMALL, permanent=12, seed=0)
    for _ in range(3):
        buf.add_episode(
            **_episode(rng, t=3, expert=True), permanent=True
        )  # 3 x 4 states... terminal: 3 slots
    perm_uids = buf.uid[:9].copy()
    for _ in range(30):
        buf.add_episode(**_episode(rng, t=3, expert=False))
    assert np.array_equal(buf.uid[:9], perm_uids)
    assert buf.num_expert() == 9
    b = buf.sample(1000, expert_fraction=0.5)
    assert b.is_expert.mean() == pytest.approx(0.5)
    b = buf.sample(1000, expert_fraction=0.25)
    assert b.is_expert.mean() == pytest.approx(0.25)
    b = buf.sample(1000)
    assert 0.05 < b.is_expert.mean() < 0.5  # uniform: the expert share of the buffer


def test_memory_per_transition_is_under_20_kb_at_90_pixels():
    buf = ReplayBuffer(capacity=1000)
    assert buf.bytes_per_transition() <= 20_000
    assert buf.bytes_per_transition() == pytest.approx(17_398, rel=0.01)


def test_prioritised_sampling_follows_priorities():
    rng = np.random.default_rng(3)
    buf = ReplayBuffer(capacity=50, space=SMALL, prioritized=True, seed=0)
    for _ in range(5):
        buf.add_episode(**_episode(rng, t=3))
    idx = np.flatnonzero(buf.has_transition)
    errors = np.full(idx.size, 1e-3)
    errors[0] = 100.0
    buf.update_priorities(idx, errors)
    b = buf.sample(500)
    assert (b.index == idx[0]).mean() > 0.5
    assert b.weight.max() == pytest.approx(1.0) and b.weight.min() < 0.5


def test_state_dict_round_trip():
    rng = np.random.default_rng(4)
    buf = ReplayBuffer(capacity=30, space=SMALL, seed=0)
    for _ in range(4):
        buf.add_episode(**_episode(rng))
    other = ReplayBuffer(capacity=30, space=SMALL, seed=0)
    for _ in range(7):  # restored over: what was here before goes
        other.add_episode(**_episode(rng))
    state = buf.state_dict()
    assert len(state["depth"]) == 12 < 30  # only the written slots: 4 episodes of 3 (no terminal state)
    other.load_state_dict(state)
    assert len(other) == len(buf) and np.array_equal(other.depth[:12], buf.depth[:12])
    assert set(other.sample(64).index) <= set(np.flatnonzero(buf._valid()))  # nothing of the old contents
    assert all(np.array_equal(other.state_dict()[k], v) for k, v in state.items())
    other.add_episode(**_episode(rng))
    assert len(other) == len(buf) + 3

    whole = {k: v for k, v in vars(buf).items() if isinstance(v, np.ndarray)}  # saved before slots were
    whole["_counters"] = state["_counters"][:4]
    older = ReplayBuffer(capacity=30, space=SMALL, seed=0)
    older.load_state_dict(whole)
    assert len(older) == len(buf) and np.array_equal(older.depth, buf.depth)
    with pytest.raises(ValueError, match="capacity 30, expected 40"):
        ReplayBuffer(capacity=40, space=SMALL, seed=0).load_state_dict(state)

    for _ in range(12):  # the ring wrapped: every slot written, saved as it is rather than copied
        buf.add_episode(**_episode(rng))
    state = buf.state_dict()
    assert state["depth"] is buf.depth and len(state["_slots"]) == 30
    other.load_state_dict(state)
    assert len(other) == len(buf) and np.array_equal(other.next_slot, buf.next_slot)


@pytest.fixture(scope="module")
def small_dataset(tmp_path_factory):
    from pixelds.data.generate import generate
    from pixelds.data.spec import GenerationSpec

    root = tmp_path_factory.mktemp("buf") / "ds"
    generate(GenerationSpec(task="block_stacking", env={"num_cubes": 3}), 10, root, workers=1, progress=False)
    return root


def test_prefill_from_a_generated_dataset(small_dataset):
    import json

    from pixelds.data.reading import load_dataset_episodes
    from pixelds.learning.prefill import prefill, selected_episodes

    meta = json.loads((small_dataset / "meta/pixelds.json").read_text())
    buf = ReplayBuffer(capacity=500)
    data = load_dataset_episodes(small_dataset)
    report = prefill(buf, data, "block_stacking", selected_episodes(data), permanent=False)
    train_eps = len(meta["split"]["train_episodes"])
    assert report["episodes"] == train_eps and report["transitions"] == 4 * train_eps  # 3 cubes: 4 actions
    assert len(buf) == buf.num_expert() == report["transitions"]
    b = buf.sample(64)
    assert b.done.sum() > 0 and (b.tau_next[b.done] == 0).all()
    # A transition's tau of the next state is one less than the state's own tau on expert data.
    assert b.reward[b.done].min() == 1.0


def test_prefill_refuses_a_dataset_made_for_another_setup(small_dataset):
    from pixelds.learning.config import TrainConfig
    from pixelds.learning.prefill import build_buffer
    from pixelds.typed_config import from_dict

    def fill(task: str, source: str, **env) -> None:
        cfg = {"task": task, "env": env, "datasets": [{"path": source}]}
        build_buffer(from_dict(TrainConfig, cfg), [source], lambda ep: [])

    with pytest.raises(PixeldsError, match="task 'block_stacking'"):
        fill("house_building_1", str(small_dataset))
    with pytest.raises(PixeldsError, match="pixels 90"):
        fill("block_stacking", str(small_dataset), num_cubes=3, pixels=64)
    with pytest.raises(PixeldsError, match="not a folder here"):
        fill("block_stacking", "/no/such/dataset")


def test_prefill_from_a_hub_repo_id_downloads_it(small_dataset, monkeypatch):
    import huggingface_hub

    from pixelds.learning.config import TrainConfig
    from pixelds.learning.prefill import build_buffer
    from pixelds.typed_config import from_dict

    calls = []

    def fake_snapshot_download(repo_id, repo_type, allow_patterns):
        calls.append((repo_id, repo_type))
        return str(small_dataset)

    monkeypatch.setattr(huggingface_hub, "snapshot_download", fake_snapshot_download)
    cfg = {"env": {"num_cubes": 3}, "datasets": [{"path": "someone/pixelds-bs3"}]}
    _, report = build_buffer(from_dict(TrainConfig, cfg), ["someone/pixelds-bs3"], lambda ep: [])
    assert calls == [("someone/pixelds-bs3", "dataset")] and report["episodes"] > 0
