"""Simulators for online collection: one env per worker process, stepped together.

The learner picks actions for all envs in one network pass, then every worker simulates its step in
parallel (the thesis ran 5 simulators). ``workers=0`` keeps a single env in this process (no IPC), which
is what tests and tiny runs use. A worker that cannot start, fails or dies ends the run with one line
saying so (never a hang: each worker holds only its own end of its pipe).
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from pixelds.errors import PixeldsError
from pixelds.faults import fault_point
from pixelds.learning.augment import Episode

if TYPE_CHECKING:
    from pixelds.learning.algorithms import Algorithm
    from pixelds.learning.config import TrainConfig, UpdateSettings


def _worker(conn, task: str, env_config: dict) -> None:
    """Serve reset/step requests; every reply is ("ok", result) or ("error", why)."""
    try:
        fault_point("worker_start")
        import pixelds

        env = pixelds.make(task, **env_config)
    except Exception as exc:
        conn.send(("error", f"could not start: {type(exc).__name__}: {exc}"))
        conn.close()
        return
    conn.send(("ok", None))
    try:
        while True:
            cmd, arg = conn.recv()
            if cmd == "close":
                break
            try:
                result = env.reset(seed=arg) if cmd == "reset" else env.step(arg)
            except Exception as exc:
                conn.send(("error", f"{cmd} failed: {type(exc).__name__}: {exc}"))
                break
            conn.send(("ok", result))
    except (EOFError, KeyboardInterrupt):
        pass
    finally:
        env.close()
        conn.close()


class EnvPool:
    """``n`` environments; ``reset(i, seed)`` and ``step(actions)`` for a set of env indices."""

    def __init__(self, task: str, env_config: dict, workers: int):
        self.task, self.env_config = task, env_config
        self.in_process = workers <= 0
        self.n = max(1, workers)
        if self.in_process:
            import pixelds

            self._env = pixelds.make(task, **env_config)
            self._conns = []
            self._procs = []
        else:
            ctx = mp.get_context("spawn")
            self._conns, self._procs = [], []
            for _ in range(self.n):
                parent, child = ctx.Pipe()
                p = ctx.Process(target=_worker, args=(child, task, env_config), daemon=True)
                p.start()
                child.close()
                self._conns.append(parent)
                self._procs.append(p)
            try:
                for i in range(self.n):
                    self._receive(i)  # each worker says it is ready, or why it is not
            except PixeldsError:
                self.close()
                raise

    def reset(self, indices: list[int], seeds: list[int]) -> list[tuple[dict, dict]]:
        if self.in_process:
            return [self._env.reset(seed=s) for s in seeds]
        for i, s in zip(indices, seeds, strict=True):
            self._conns[i].send(("reset", s))
        return [self._receive(i) for i in indices]

    def step(self, indices: list[int], actions: np.ndarray) -> list[tuple[Any, ...]]:
        if self.in_process:
            return [self._env.step(a) for a in actions]
        for i, a in zip(indices, actions, strict=True):
            self._conns[i].send(("step", a))
        return [self._receive(i) for i in indices]

    def _receive(self, i: int):
        try:
            status, payload = self._conns[i].recv()
        except (EOFError, OSError):
            p = self._procs[i]
            p.join(timeout=5)
            raise PixeldsError(
                f"online simulator worker {i} died (exit code {p.exitcode}): killed, out of memory or "
                "crashed in the simulator; rerun with --resume to continue from the last checkpoint"
            ) from None
        if status == "error":
            raise PixeldsError(f"online simulator worker {i} {payload}")
        return payload

    def close(self) -> None:
        if self.in_process:
            self._env.close()
            return
        for c in self._conns:
            with contextlib.suppress(BrokenPipeError, OSError):
                c.send(("close", None))
        for p in self._procs:
            p.join(timeout=5)
            if p.is_alive():
                p.terminate()

    def __enter__(self) -> EnvPool:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class OnlineCollector:
    """Online episodes on an :class:`EnvPool`: seeded, stepped together, handed back when they end.

    Episode ``k`` of a run uses seed ``seed_start + k``, so every training episode is reproducible and a
    resumed run starts where its checkpoint stopped.
    """

    def __init__(self, pool: EnvPool, seed_start: int, first: int, total: int, expert_access: bool):
        self.pool, self.seed_start, self.total = pool, seed_start, total
        self.started = first  # episodes started so far (the finished ones, on a resume)
        self.expert_access = expert_access
        self.episodes: dict[int, dict] = {}
        self.idle = list(range(pool.n))

    def step(self, act: Callable) -> tuple[int, list[tuple[dict, bool]]]:
        """Start episodes on idle envs, pick every running env's action with ``act(observations,
        expert_actions)`` (-> actions, whether each was the expert's; expert actions are None without
        expert access) and step them all. The number of envs stepped (0 once every episode is done) and
        the episodes that ended, each with whether it terminated."""
        self._start_idle()
        active = sorted(self.episodes)
        if not active:
            return 0, []
        obs = [self.episodes[i]["obs"][-1] for i in active]
        experts = [
            self.episodes[i]["info"][-1]["expert_action"] if self.expert_access else None for i in active
        ]
        actions, took_expert = act(obs, experts)
        finished = []
        for i, a, e, (o, r, term, trunc, info) in zip(
            active, actions, took_expert, self.pool.step(active, actions), strict=True
        ):
            ep = self.episodes[i]
            ep["obs"].append(o)
            ep["info"].append(info)
            ep["actions"].append(a)
            ep["rewards"].append(float(r))
            ep["expert"].append(bool(e))
            if term or trunc:
                finished.append((self.episodes.pop(i), bool(term)))
                self.idle.append(i)
        return len(active), finished

    def _start_idle(self) -> None:
        starting = self.idle[: max(0, self.total - self.started)]  # never more than total episodes
        if not starting:
            return
        seeds = [self.seed_start + self.started + k for k in range(len(starting))]
        self.started += len(starting)
        for i, seed, (obs, info) in zip(starting, seeds, self.pool.reset(starting, seeds), strict=True):
            self.episodes[i] = {
                "seed": seed,
                "obs": [obs],
                "info": [info],
                "actions": [],
                "rewards": [],
                "expert": [],
            }
        self.idle = [i for i in self.idle if i not in starting]


def to_episode(
    ep: dict, terminal: bool, expert_access: bool, self_imitate: bool = False, keep_optimal: bool = False
) -> Episode:
    """A finished online episode as the buffer stores it; without expert access its labels and tau*
    are unknown (-1), so nothing downstream can learn from the expert. ``self_imitate`` labels a
    successful episode with its own actions instead: they reached the goal, so behaviour cloning may copy
    them as it copies a demonstration (success-filtered behaviour cloning). ``keep_optimal`` labels each
    action that lowered tau* by one with itself rather than the expert's choice."""
    infos = ep["info"]
    actions = np.stack(ep["actions"])
    if self_imitate and infos[-1]["success"]:
        labels = np.concatenate([actions, np.full((1, 3), -1)])  # the goal state has no action
        is_expert = np.ones(len(actions), dtype=bool)
    else:
        labels = np.stack([i["expert_action"] if expert_access else np.full(3, -1) for i in infos])
        is_expert = np.array(ep["expert"], dtype=bool)
        if keep_optimal and expert_access:
            tau = np.array([i["tau_star"] for i in infos])
            optimal = (tau[1:] == tau[:-1] - 1) & (tau[:-1] > 0)
            labels[:-1][optimal] = actions[optimal]
    return Episode(
        depth=np.stack([o["depth"] for o in ep["obs"]]),
        in_hand=np.stack([o["in_hand"] for o in ep["obs"]]),
        holding=np.array([o["holding"] for o in ep["obs"]], dtype=bool),
        action=actions,
        expert_action=labels,
        reward=np.array(ep["rewards"], dtype=np.float32),
        tau=np.array([i["tau_star"] if expert_access else -1 for i in infos]),
        terminal=terminal,
        is_expert=is_expert,
    )


class EpisodeStore:
    """Where finished online episodes go: into the replay buffer (with SE(2) copies where the recipe
    asks) when a loss can learn from them, their expert queries counted."""

    def __init__(self, buffer, augmenter, cfg: TrainConfig, online_settings: UpdateSettings):
        from pixelds.learning.algorithms import ALGORITHMS

        self.buffer, self.augmenter, self.online = buffer, augmenter, cfg.online
        self.algo, self.copies = ALGORITHMS[cfg.algo.name], cfg.augment.online
        self.reads = reads_online_states(self.algo, online_settings.stage_weight)

    def add(self, ep: dict, terminal: bool) -> int:
        """Store ``ep``; the expert queries it used."""
        episode = to_episode(
            ep,
            terminal,
            self.online.expert_access,
            self_imitate=self.online.self_imitation,
            keep_optimal=self.online.keep_optimal_actions,
        )
        if learnable(episode, self.algo.value is not None):
            extra = self.augmenter.copies(episode) if self.copies else []
            for copy_or_original in (episode, *extra):
                self.buffer.add_episode(**vars(copy_or_original))
        return expert_queries(ep, self.online.expert_access, self.reads)


def learnable(episode: Episode, has_value_term: bool) -> bool:
    """Whether any loss term can learn from a stored episode: a value term from every transition, an
    imitation term only from labelled ones (a failed episode without expert access has none)."""
    return has_value_term or bool((episode.expert_action[:-1] >= 0).all(axis=1).any())


def reads_online_states(algo: Algorithm, stage_weight: float) -> bool:
    """Whether training reads the expert's answer (label or tau*) of every online state it stores."""
    return algo.value == "qstar" or algo.imitation_on == "labelled" or stage_weight > 0


def query_report(demonstration_states: int, online_states: int) -> dict:
    """``eval_info.json``'s ``expert_queries``: the states whose expert answer training used."""
    return {
        "total": demonstration_states + online_states,
        "demonstration_states": demonstration_states,
        "online_states": online_states,
    }


def expert_queries(ep: dict, expert_access: bool, reads_online_states: bool) -> int:
    """The states of a finished online episode whose expert answer training used: every acting state
    when the algorithm reads online labels or tau* (``reads_online_states``, with expert access), else
    those where the expert's action was executed (guided exploration)."""
    if expert_access and reads_online_states:
        return len(ep["actions"])
    return int(sum(ep["expert"]))
