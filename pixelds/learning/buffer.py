"""Replay buffer for pixel-wise pick/place transitions, compact and pre-fillable from datasets.

Storage is by *state slot*: slot ``i`` holds a state (heights as uint16 in 0.1 mm steps, exact for
everything pixelds stores, 17 KB at 90 x 90) plus the transition taken from it. A transition's next
state is another slot, referenced by index and by that slot's insertion id, so a state is never stored
twice and a transition whose next state was overwritten is simply no longer sampled. Terminal
transitions (success, invalid scene) need no next state; the state after a truncated episode's last
action takes a slot of its own that is never sampled as a transition.

Two regions: ``[0, permanent)`` is filled once and never evicted (expert demonstrations, if asked);
the rest is a ring. Sampling draws a configurable fraction from expert transitions (ADET: half), and
can be prioritised (proportional, with importance weights).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pixelds.data.features import HEIGHT_QUANTUM
from pixelds.env.action_space import ActionSpace

MAX_HEIGHT = 65535 * HEIGHT_QUANTUM  # stored as uint16 steps of the dataset's 0.1 mm


def to_u16(h: np.ndarray) -> np.ndarray:
    q = np.rint(np.asarray(h, dtype=np.float64) / HEIGHT_QUANTUM)
    if q.min(initial=0) < 0 or q.max(initial=0) > 65535:
        raise ValueError(f"heights must lie in [0, {MAX_HEIGHT:.2f}] m to be stored exactly")
    return q.astype(np.uint16)


def from_u16(q: np.ndarray) -> np.ndarray:
    return q.astype(np.float32) * np.float32(HEIGHT_QUANTUM)


@dataclass
class Batch:
    """A sampled minibatch (numpy, float heights in metres); ``index`` for priority updates."""

    depth: np.ndarray  # (B, H, W) float32
    in_hand: np.ndarray  # (B, s, s)
    holding: np.ndarray  # (B,) bool
    action: np.ndarray  # (B, 3) int64
    expert_action: np.ndarray  # (B, 3) int64, -1 where unknown
    reward: np.ndarray  # (B,) float32
    done: np.ndarray  # (B,) bool: no bootstrapping from the next state
    tau: np.ndarray  # (B,) int64: tau* of the state (-1 unknown), the target of a stage head
    tau_next: np.ndarray  # (B,) int64: tau* of the next state (-1 invalid / unknown)
    next_depth: np.ndarray
    next_in_hand: np.ndarray
    next_holding: np.ndarray
    is_expert: np.ndarray  # (B,) bool: the executed action was the expert's
    weight: np.ndarray  # (B,) float32 importance weights (1 without prioritisation)
    index: np.ndarray  # (B,) int64 slot indices


class ReplayBuffer:
    def __init__(
        self,
        capacity: int = 100_000,
        space: ActionSpace | None = None,  # None: the default 90 x 90 x 8, 24 x 24 in hand
        permanent: int = 0,
        prioritized: bool = False,
        alpha: float = 0.6,
        beta: float = 0.4,
        seed: int = 0,
    ):
        if capacity < 2 or not 0 <= permanent < capacity:
            raise ValueError("buffer: need capacity >= 2 and 0 <= permanent < capacity")
        space = space or ActionSpace()
        n, s, pixels = capacity, space.in_hand_size, space.pixels
        self.capacity, self.space = capacity, space
        self.permanent = permanent
        self.depth = np.zeros((n, pixels, pixels), np.uint16)
        self.in_hand = np.zeros((n, s, s), np.uint16)
        self.holding = np.zeros(n, bool)
        self.action = np.full((n, 3), -1, np.int16)
        self.expert_action = np.full((n, 3), -1, np.int16)
        self.reward = np.zeros(n, np.float32)
        self.done = np.zeros(n, bool)
        self.tau = np.full(n, -1, np.int16)
        self.tau_next = np.full(n, -1, np.int16)
        self.is_expert = np.zeros(n, bool)
        self.has_transition = np.zeros(n, bool)  # slot holds a sampleable transition
        self.next_slot = np.full(n, -1, np.int64)
        self.next_uid = np.full(n, -1, np.int64)
        self.uid = np.full(n, -1, np.int64)  # insertion id of the state in each slot
        self.priority = np.zeros(n, np.float32) if prioritized else None
        self.alpha, self.beta = alpha, beta
        self._next_uid = 0
        self._perm_fill = 0
        self._ring_pos = permanent
        self._ring_full = False
        self.rng = np.random.default_rng(seed)

    # ----------------------------------------------------------------- sizes
    @property
    def nbytes(self) -> int:
        arrays = [v for v in vars(self).values() if isinstance(v, np.ndarray)]
        return int(sum(a.nbytes for a in arrays))

    def bytes_per_transition(self) -> float:
        return self.nbytes / self.capacity

    def __len__(self) -> int:
        return int(self._valid().sum())

    def num_expert(self) -> int:
        return int((self._valid() & self.is_expert).sum())

    # ----------------------------------------------------------------- writing
    def _alloc(self, permanent: bool) -> int:
        if permanent and self._perm_fill < self.permanent:
            i = self._perm_fill
            self._perm_fill += 1
            return i
        if self.capacity == self.permanent:
            raise ValueError("buffer has no ring region left")
        i = self._ring_pos
        self._ring_pos += 1
        if self._ring_pos >= self.capacity:
            self._ring_pos = self.permanent
            self._ring_full = True
        return i

    def _put_state(self, slot: int, depth: np.ndarray, in_hand: np.ndarray, holding: bool) -> None:
        self.depth[slot] = to_u16(depth)
        self.in_hand[slot] = to_u16(in_hand)
        self.holding[slot] = bool(holding)
        self.uid[slot] = self._next_uid
        self._next_uid += 1
        self.has_transition[slot] = False
        self.next_slot[slot] = -1
        self.next_uid[slot] = -1
        self.action[slot] = -1
        self.expert_action[slot] = -1
        if self.priority is not None:
            self.priority[slot] = 0.0

    def add_episode(
        self,
        depth: np.ndarray,
        in_hand: np.ndarray,
        holding: np.ndarray,
        action: np.ndarray,
        expert_action: np.ndarray,
        reward: np.ndarray,
        tau: np.ndarray,
        terminal: bool,
        is_expert: np.ndarray,
        permanent: bool = False,
    ) -> None:
        """Store one episode of ``T + 1`` states and ``T`` transitions.

        ``depth``, ``in_hand``, ``holding``, ``expert_action``, ``tau`` have ``T + 1`` entries (states);
        ``action``, ``reward``, ``is_expert`` have ``T`` (transitions). ``terminal``: the episode ended in
        success or an invalid scene (its last state needs no slot).
        """
        t = len(action)
        if not (len(depth) == len(in_hand) == len(holding) == len(expert_action) == len(tau) == t + 1):
            raise ValueError("episode arrays: states need T + 1 entries, transitions T")
        keep_last = not terminal
        slots = [self._alloc(permanent) for _ in range(t + (1 if keep_last else 0))]
        for k, slot in enumerate(slots):
            self._put_state(slot, depth[k], in_hand[k], holding[k])
        for k in range(t):
            slot = slots[k]
            self.action[slot] = action[k]
            self.expert_action[slot] = expert_action[k]
            self.reward[slot] = reward[k]
            last = k == t - 1
            self.done[slot] = bool(last and terminal)
            self.tau[slot] = tau[k]
            self.tau_next[slot] = tau[k + 1]
            self.is_expert[slot] = bool(is_expert[k])
            if not (last and terminal):
                nxt = slots[k + 1]
                self.next_slot[slot] = nxt
                self.next_uid[slot] = self.uid[nxt]
            self.has_transition[slot] = True
            if self.priority is not None:
                self.priority[slot] = self._max_priority()

    def _max_priority(self) -> float:
        assert self.priority is not None
        m = float(self.priority.max(initial=0.0))
        return m if m > 0 else 1.0

    # ----------------------------------------------------------------- reading
    def _valid(self) -> np.ndarray:
        ok = self.has_transition.copy()
        needs_next = ok & ~self.done
        nxt = self.next_slot[needs_next]
        ok[needs_next] = (nxt >= 0) & (self.uid[np.maximum(nxt, 0)] == self.next_uid[needs_next])
        return ok

    def sample(self, batch_size: int, expert_fraction: float | None = None) -> Batch:
        """A minibatch; ``expert_fraction`` of it from expert transitions when both kinds exist."""
        valid = self._valid()
        pool = np.flatnonzero(valid)
        if pool.size == 0:
            raise ValueError("cannot sample from an empty buffer")
        if expert_fraction is None:
            idx = self._draw(pool, batch_size)
        else:
            expert = np.flatnonzero(valid & self.is_expert)
            other = np.flatnonzero(valid & ~self.is_expert)
            k = int(round(expert_fraction * batch_size))
            if expert.size == 0:
                k = 0
            elif other.size == 0:
                k = batch_size
            idx = np.concatenate([self._draw(expert, k), self._draw(other, batch_size - k)])
        return self._gather(idx, valid_count=pool.size)

    def _draw(self, pool: np.ndarray, k: int) -> np.ndarray:
        if k == 0:
            return np.zeros(0, np.int64)
        if self.priority is None:
            return pool[self.rng.integers(0, pool.size, size=k)]
        p = self.priority[pool].astype(np.float64) ** self.alpha
        p /= p.sum()
        return pool[self.rng.choice(pool.size, size=k, p=p)]

    def _gather(self, idx: np.ndarray, valid_count: int) -> Batch:
        nxt = np.where(self.done[idx], idx, self.next_slot[idx])  # terminal: any slot, never used
        if self.priority is None:
            weight = np.ones(len(idx), np.float32)
        else:
            pri = self.priority[self._valid()].astype(np.float64) ** self.alpha
            p = self.priority[idx].astype(np.float64) ** self.alpha / pri.sum()
            w = (valid_count * p) ** (-self.beta)
            weight = (w / w.max()).astype(np.float32)
        return Batch(
            depth=from_u16(self.depth[idx]),
            in_hand=from_u16(self.in_hand[idx]),
            holding=self.holding[idx].copy(),
            action=self.action[idx].astype(np.int64),
            expert_action=self.expert_action[idx].astype(np.int64),
            reward=self.reward[idx].copy(),
            done=self.done[idx].copy(),
            tau=self.tau[idx].astype(np.int64),
            tau_next=self.tau_next[idx].astype(np.int64),
            next_depth=from_u16(self.depth[nxt]),
            next_in_hand=from_u16(self.in_hand[nxt]),
            next_holding=self.holding[nxt].copy(),
            is_expert=self.is_expert[idx].copy(),
            weight=weight,
            index=idx.astype(np.int64),
        )

    def update_priorities(self, index: np.ndarray, td_error: np.ndarray, eps: float = 1e-3) -> None:
        if self.priority is not None:
            self.priority[index] = np.abs(td_error).astype(np.float32) + eps

    # ----------------------------------------------------------------- persistence
    def state_dict(self) -> dict[str, np.ndarray]:
        """The slots ever written (``_slots``) and the counters: a buffer far from full saves small."""
        used = np.flatnonzero(self.uid >= 0)
        full = len(used) == self.capacity  # then the arrays as they are, not a copy the size of the buffer
        out = {k: v if full else v[used] for k, v in vars(self).items() if isinstance(v, np.ndarray)}
        out["_slots"] = used
        out["_counters"] = np.array(
            [self._next_uid, self._perm_fill, self._ring_pos, int(self._ring_full), self.capacity],
            dtype=np.int64,
        )
        return out

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        """Restore a ``state_dict`` (or a whole-array one, saved before slots were) over this buffer."""
        counters = state["_counters"]
        if "_slots" in state and int(counters[4]) != self.capacity:
            raise ValueError(f"buffer state has capacity {int(counters[4])}, expected {self.capacity}")
        slots = state.get("_slots")
        arrays = {
            k: v for k, v in state.items() if k in vars(self) and isinstance(getattr(self, k), np.ndarray)
        }
        for k, v in arrays.items():
            mine = getattr(self, k)
            want = (len(mine) if slots is None else len(slots), *mine.shape[1:])
            if v.shape != want:
                raise ValueError(f"buffer state {k!r} has shape {v.shape}, expected {want}")
        if slots is not None:  # slots never written there hold nothing here either
            self.uid.fill(-1)
            self.has_transition.fill(False)
            if self.priority is not None:
                self.priority.fill(0.0)
        for k, v in arrays.items():
            if slots is None:
                setattr(self, k, v.copy())
            else:
                getattr(self, k)[slots] = v
        self._next_uid, self._perm_fill, self._ring_pos, ring_full = (int(x) for x in counters[:4])
        self._ring_full = bool(ring_full)
