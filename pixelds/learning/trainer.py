"""One trainer loop for every algorithm: pre-fill, offline pretraining, online fine-tuning, evaluation.

1. The replay buffer is pre-filled from the config's datasets (generated first when a dataset has a
   ``generate`` section and does not exist yet); their expert transitions can be permanent.
2. ``pretrain.updates`` offline updates (with ``pretrain.algo``, e.g. ``bc``, or the main algorithm).
3. ``online.episodes`` episodes collected by ``online.workers`` simulators, ``updates_per_step``
   gradient updates per environment step, target syncs, gradient clipping, eps annealed per episode.
4. Held-out evaluation every ``eval.every`` episodes and at the end (``eval_info.json``).

Checkpoints every ``pretrain.checkpoint_every`` offline updates, after pretraining and every
``checkpoint_every`` online episodes make ``resume=True`` continue a killed run from its last checkpoint.
"""

from __future__ import annotations

import copy
import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch

from pixelds.env.seeds import EVAL_SEED_START
from pixelds.errors import PixeldsError
from pixelds.learning.algorithms import ALGORITHMS, Algorithm, TensorBatch, compute_loss
from pixelds.learning.allocator import retain_freed_memory
from pixelds.learning.augment import Episode, augment_batch, se2_copies
from pixelds.learning.buffer import ReplayBuffer
from pixelds.learning.collector import EnvPool
from pixelds.learning.config import TrainConfig
from pixelds.learning.datasets import prepare_datasets
from pixelds.learning.evaluate import Policy, expert_policy, greedy_policy, run_episodes
from pixelds.learning.network_source import resolve_network
from pixelds.learning.networks import PixelQNetwork, build_network, load_weights, save_network
from pixelds.learning.policy import select_actions
from pixelds.learning.prefill import load_dataset_episodes, prefill, resolve_dataset, selected_episodes
from pixelds.learning.relayout import relayout_batch
from pixelds.learning.run_dir import RunDir
from pixelds.learning.schedules import linear_schedule, online_lr, pretrain_lr, set_lr


@dataclass
class TrainerState:
    phase: str = "pretrain"  # pretrain -> online -> done
    pretrain_updates: int = 0
    episode: int = 0  # online episodes finished
    env_steps: int = 0
    updates: int = 0  # all gradient updates (pretrain + online)
    wall_s: float = 0.0
    best_valid: float | None = None  # best success on the selection seeds so far (eval.valid_episodes)
    best_episode: int | None = None  # online episode after which that network was scored
    best_updates: int | None = None  # and the gradient updates it had had


def resolve_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise PixeldsError(f"device {name!r} asked for, but no CUDA device is available here; use device=cpu")
    return torch.device(name)


def resolve_exploration(algo: Algorithm, cfg: TrainConfig) -> str:
    mode = algo.exploration if cfg.online.exploration == "auto" else cfg.online.exploration
    if cfg.online.episodes > 0 and not cfg.online.expert_access:
        needs = algo.online_needs(mode)
        if needs:
            raise PixeldsError(
                f"algorithm {algo.name} online needs a live expert ({'; '.join(needs)}), but "
                "online.expert_access is false; enable it, or pick another algorithm"
                + (" or online.exploration=noise" if mode == "guided" else "")
            )
    return mode


def batch_size_for(algo: Algorithm, cfg: TrainConfig) -> int:
    return cfg.algo.batch_size or (32 if algo.dqn_family else 16)


class Trainer:
    def __init__(self, cfg: TrainConfig, run_dir: str | Path, resume: bool = False, progress: bool = True):
        self.cfg = cfg
        self.run = RunDir(run_dir)
        self.resume = resume
        self.progress = progress
        self.device = resolve_device(cfg.device)
        self.algo = ALGORITHMS[cfg.algo.name]
        self.pre_algo = ALGORITHMS[cfg.pretrain.algo or cfg.algo.name]
        self.exploration = resolve_exploration(self.algo, cfg)
        self.env_cfg = cfg.env
        self.state = TrainerState()
        self.rng = np.random.default_rng(cfg.seed)
        torch.manual_seed(cfg.seed)
        if cfg.threads is not None:
            # Several torch processes on few cores stall each other's spinning worker threads.
            torch.set_num_threads(cfg.threads)
        retain_freed_memory()
        # A confident map-wide softmax over ~65k actions has probabilities below 1e-38, and their
        # gradients then run through every backward convolution as denormals, each one a slow microcode
        # assist: a behaviour-cloning run here slowed from 0.85 to 6.7 s per update. Flush them to zero,
        # after numpy has measured (and cached) its float limits, which it cannot do with flushing on.
        np.finfo(np.float32), np.finfo(np.float64)
        torch.set_flush_denormal(True)
        self._loss_log: list[dict] = []
        self._wall0 = -time.perf_counter()
        # Its own stream, so augmentation never shifts the draws of exploration or sampling.
        self._augment_rng = np.random.default_rng([cfg.seed, 0xA6])
        self._best_net = None  # copy of the best network on the selection seeds (eval.valid_episodes)
        self._scored_updates: int | None = None  # updates of the network last scored for selection
        # The learner. The buffer is built in train(), once the datasets exist (they set its size).
        self.net = build_network(cfg.network).to(self.device)
        uses_target = self.algo.uses_target_network or self.pre_algo.uses_target_network
        self.target = copy.deepcopy(self.net).eval() if uses_target else None
        self.opt = torch.optim.Adam(self.net.parameters(), lr=cfg.algo.lr)
        self.buf: ReplayBuffer | None = None

    # ------------------------------------------------------------------ setup
    def _build_buffer(self, sources: list[str]) -> dict:
        """The replay buffer, pre-filled from the datasets (each read once); the pre-fill report."""
        cfg = self.cfg
        loaded = [load_dataset_episodes(resolve_dataset(s)) for s in sources]
        permanent_needed = sum(
            sum(b - a for a, b in selected_episodes(data, ds.split, ds.max_episodes))
            * (1 + cfg.augment.copies)
            for ds, data in zip(cfg.datasets, loaded, strict=True)
            if ds.permanent
        )
        self.buf = ReplayBuffer(
            max(cfg.buffer.capacity, permanent_needed + 1024),
            self.env_cfg.action_space,
            permanent=permanent_needed,
            prioritized=cfg.buffer.prioritized,
            seed=cfg.seed,
        )
        report = {"episodes": 0, "transitions": 0, "copy_transitions": 0, "sources": []}
        for ds, data in zip(cfg.datasets, loaded, strict=True):
            r = prefill(
                self.buf,
                [data],
                cfg.task,
                permanent=ds.permanent,
                max_episodes=ds.max_episodes,
                split=ds.split,
                copies=self._copies if cfg.augment.copies > 0 else None,
            )
            r["sources"][0]["source"] = ds.path
            for key in ("episodes", "transitions", "copy_transitions", "sources"):
                report[key] += r[key]
        return report

    def _copies(self, episode: Episode) -> list[Episode]:
        aug = self.cfg.augment
        return se2_copies(
            episode, aug.copies, self.env_cfg.action_space, self._augment_rng, max_shift=aug.max_shift
        )

    # ------------------------------------------------------------------ updates
    def _update(self, algo: Algorithm, online: bool = False) -> dict:
        net, target, opt, buf = self.net, self.target, self.opt, self.buf
        cfg = self.cfg.algo
        frac = cfg.expert_fraction if cfg.expert_fraction is not None else algo.expert_fraction
        batch = buf.sample(batch_size_for(algo, self.cfg), expert_fraction=frac)
        aug = self.cfg.augment
        if aug.relayout > 0:
            res = self.env_cfg.workspace_size / self.env_cfg.pixels
            batch, _ = relayout_batch(batch, res, self.env_cfg.num_rotations, self._augment_rng, aug.relayout)
        if aug.per_batch or (online and aug.per_batch_online):
            batch, _ = augment_batch(batch, self.env_cfg.action_space, self._augment_rng, aug.max_shift)
        tb = TensorBatch.from_numpy(batch, self.device)
        temperature = cfg.temperature if cfg.temperature is not None else algo.temperature
        loss, terms, errors = compute_loss(
            algo, net, target, tb, cfg.gamma, cfg.ce_weight, temperature, cfg.margin, cfg.stage_weight
        )
        opt.zero_grad(set_to_none=True)
        loss.backward()
        if cfg.grad_clip > 0:
            # The optimizer's own list: net.parameters() walks the module tree through a memo set, and
            # e2cnn's basis-expansion modules hash alike and compare by value, which costs 0.14 s a call.
            params = [p for group in opt.param_groups for p in group["params"]]
            torch.nn.utils.clip_grad_norm_(params, cfg.grad_clip)
        opt.step()
        buf.update_priorities(batch.index, errors.cpu().numpy())
        self.state.updates += 1
        if target is not None and self.state.updates % cfg.target_update == 0:
            target.load_state_dict(net.state_dict())
        return terms

    def _drain_losses(self) -> dict:
        if not self._loss_log:
            return {}
        keys = {k for d in self._loss_log for k in d}
        out = {k: float(np.mean([d[k] for d in self._loss_log if k in d])) for k in keys}
        self._loss_log.clear()
        return out

    # ------------------------------------------------------------------ checkpoints
    def _elapsed(self) -> float:
        return time.perf_counter() + self._wall0

    def _checkpoint(self) -> None:
        net, target, opt, buf = self.net, self.target, self.opt, self.buf
        s = self.state
        s.wall_s = self._elapsed()
        name = f"ckpt-{s.updates:09d}-{s.episode:07d}"

        env = self.cfg.env.overrides()

        def write(folder: Path) -> None:
            save_network(
                net, folder / "network", extra={"task": self.cfg.task, "env": env, "run": self.cfg.name}
            )
            if target is not None:
                save_network(target, folder / "target")
            if self._best_net is not None:
                save_network(self._best_net, folder / "best", extra={"task": self.cfg.task, "env": env})
            torch.save(
                {"optimizer": opt.state_dict(), "torch_rng": torch.get_rng_state()}, folder / "optim.pt"
            )
            (folder / "state.json").write_text(
                json.dumps(
                    {
                        "trainer": asdict(s),
                        "numpy_rng": self.rng.bit_generator.state,
                        "augment_rng": self._augment_rng.bit_generator.state,
                    },
                    indent=2,
                )
            )
            if self.cfg.save_buffer:
                np.savez(folder / "buffer.npz", **buf.state_dict())

        self.run.save_checkpoint(name, write)

    def _init_folder(self) -> Path:
        try:
            return resolve_network(self.cfg.init)
        except (ValueError, PixeldsError) as exc:
            raise PixeldsError(f"init: {exc}") from None

    def _load_init(self, folder: Path) -> None:
        try:
            load_weights(self.net, folder)
        except ValueError as exc:
            raise PixeldsError(f"init: {exc}") from None
        if self.target is not None:
            self.target.load_state_dict(self.net.state_dict())

    def _restore(self) -> bool:
        net, target, opt, buf = self.net, self.target, self.opt, self.buf
        ckpt = self.run.latest_checkpoint(
            require=("network", "target") if target is not None else ("network",)
        )
        if ckpt is None:
            return False
        self.run.set_aside_after(ckpt)
        load_weights(net, ckpt / "network")
        if target is not None and (ckpt / "target").exists():
            load_weights(target, ckpt / "target")
        if (ckpt / "best").exists():
            self._best_net = load_weights(copy.deepcopy(net), ckpt / "best").eval()
        blob = torch.load(ckpt / "optim.pt", weights_only=False)
        opt.load_state_dict(blob["optimizer"])
        torch.set_rng_state(blob["torch_rng"])
        meta = json.loads((ckpt / "state.json").read_text())
        self.state = TrainerState(**meta["trainer"])
        self.rng.bit_generator.state = meta["numpy_rng"]
        self._augment_rng.bit_generator.state = meta["augment_rng"]
        if (ckpt / "buffer.npz").is_file():
            with np.load(ckpt / "buffer.npz") as z:
                buf.load_state_dict({k: z[k] for k in z.files})
        self.run.truncate_metrics(self.state.updates, self.state.episode)
        return True

    # ------------------------------------------------------------------ main loop
    def train(self) -> dict:
        with self.run.lock():
            return self._train()

    def _train(self) -> dict:
        cfg = self.cfg
        self.run.prepare(cfg, self.resume)
        t0 = time.perf_counter()
        # A resumed run has its weights; a fresh one finds its init network before generating datasets.
        init = self._init_folder() if cfg.init and not self.run.latest_checkpoint() else None
        prefill_report = self._build_buffer(prepare_datasets(cfg, self.progress))
        resumed = self.resume and self._restore()
        if self.resume and not resumed:
            self.run.reset_metrics()  # killed before its first checkpoint: it starts over
        if init is not None and not resumed:
            self._load_init(init)
        # wall_s counts on from the checkpoint's: monotone across resumes (time lost to a kill after the
        # last checkpoint is not counted, as its metrics rows are dropped too).
        self._wall0 = self.state.wall_s - t0
        if self.state.phase == "pretrain":
            self._pretrain()
            if cfg.eval.every > 0 and cfg.online.episodes > 0:
                self._log_eval_point(test=True)  # the curve's first point: before online
            self.state.phase = "online"
            self._checkpoint()
        if self.state.phase == "online":
            if cfg.online.episodes > self.state.episode:
                self._online()
            if cfg.eval.valid_episodes > 0 and self._scored_updates != self.state.updates:
                # Updates after the last evaluation made a network no evaluation has seen: the last one.
                self._log_eval_point(test=False)
            self.state.phase = "done"
            self._checkpoint()
        result = self._final_eval()
        result.update(
            prefill=prefill_report,
            resumed=resumed,
            state=asdict(self.state),
            wall_s=self._elapsed(),
        )
        self.run.write_json("eval_info.json", result)
        return result

    def _pretrain(self) -> None:
        from tqdm import tqdm

        cfg = self.cfg
        total = cfg.pretrain.updates
        if total <= 0:
            return
        if len(self.buf) == 0:
            raise PixeldsError("pretrain.updates > 0 but the buffer is empty: list datasets to pre-fill from")
        bar = tqdm(
            total=total, initial=self.state.pretrain_updates, desc="pretrain", disable=not self.progress
        )
        log_every = max(1, min(100, total // 20))
        self.net.train()
        while self.state.pretrain_updates < total:
            set_lr(self.opt, pretrain_lr(cfg, self.state.pretrain_updates))
            self._loss_log.append(self._update(self.pre_algo))
            self.state.pretrain_updates += 1
            bar.update(1)
            if self.state.pretrain_updates % log_every == 0 or self.state.pretrain_updates == total:
                losses = self._drain_losses()
                bar.set_postfix(loss=f"{losses.get('loss', 0):.4f}", refresh=False)
                self.run.append_metrics(
                    {
                        "phase": "pretrain",
                        "episode": 0,
                        "env_steps": 0,
                        "updates": self.state.updates,
                        **losses,
                        "wall_s": self._elapsed(),
                    }
                )
            done = self.state.pretrain_updates
            select = cfg.pretrain.select_every
            if select > 0 and (done % select == 0 or done == total):
                self._log_eval_point(test=False)  # before any checkpoint here, so a resume keeps its score
            every = cfg.pretrain.checkpoint_every
            if every > 0 and done % every == 0 and done < total:
                self._checkpoint()  # the one at the end follows in train()
        bar.close()
        set_lr(self.opt, online_lr(cfg, self.state.episode))

    def _online(self) -> None:
        from tqdm import tqdm

        cfg, on = self.cfg, self.cfg.online
        if on.seed_start + on.episodes > EVAL_SEED_START:
            raise PixeldsError("online.seed_start: training episodes would use evaluation seeds")
        n_envs = max(1, on.workers)
        net = self.net
        pool = EnvPool(cfg.task, cfg.env.overrides(), on.workers)
        bar = tqdm(
            total=on.episodes, initial=self.state.episode, desc="online", unit="ep", disable=not self.progress
        )
        started = self.state.episode
        episodes: dict[int, dict] = {}
        pending_updates = 0.0
        successes: list[bool] = []
        try:
            idle = list(range(n_envs))
            while self.state.episode < on.episodes:
                # Start new episodes on idle envs (seeded, so every training episode is reproducible).
                starting = [i for i in idle if started < on.episodes]
                if starting:
                    seeds = [on.seed_start + started + k for k in range(len(starting))]
                    started += len(starting)
                    for i, seed, (obs, info) in zip(
                        starting, seeds, pool.reset(starting, seeds), strict=True
                    ):
                        episodes[i] = {
                            "seed": seed,
                            "obs": [obs],
                            "info": [info],
                            "actions": [],
                            "rewards": [],
                            "expert": [],
                        }
                    idle = [i for i in idle if i not in starting]
                active = sorted(episodes)
                if not active:
                    break
                eps = linear_schedule(self.state.episode, on.eps_start, on.eps_end, on.eps_episodes)
                obs = [episodes[i]["obs"][-1] for i in active]
                experts = [
                    episodes[i]["info"][-1]["expert_action"] if on.expert_access else None for i in active
                ]
                net.eval()
                actions, took_expert = select_actions(
                    net, obs, experts, self.exploration, eps, on.noise_c, self.rng, self.device
                )
                net.train()
                results = pool.step(active, actions)
                self.state.env_steps += len(active)
                for i, a, e, (o, r, term, trunc, info) in zip(
                    active, actions, took_expert, results, strict=True
                ):
                    ep = episodes[i]
                    ep["obs"].append(o)
                    ep["info"].append(info)
                    ep["actions"].append(a)
                    ep["rewards"].append(float(r))
                    ep["expert"].append(bool(e))
                    if term or trunc:
                        row = self._finish_episode(episodes.pop(i), bool(term), eps, successes)
                        idle.append(i)
                        bar.update(1)
                        bar.set_postfix(
                            success=f"{np.mean(successes[-50:]):.2f}", eps=f"{eps:.2f}", refresh=False
                        )
                        self._log_eval_and_checkpoint(row)
                pending_updates += on.updates_per_step * len(active)
                set_lr(self.opt, online_lr(cfg, self.state.episode))
                while pending_updates >= 1 and len(self.buf) > 0:
                    self._loss_log.append(self._update(self.algo, online=True))
                    pending_updates -= 1
        finally:
            pool.close()
            bar.close()

    def _finish_episode(self, ep: dict, terminal: bool, eps: float, successes: list) -> dict:
        """Store a finished episode in the buffer; its metrics row."""
        on = self.cfg.online
        infos = ep["info"]
        known = on.expert_access
        episode = Episode(
            depth=np.stack([o["depth"] for o in ep["obs"]]),
            in_hand=np.stack([o["in_hand"] for o in ep["obs"]]),
            holding=np.array([o["holding"] for o in ep["obs"]], dtype=bool),
            action=np.stack(ep["actions"]),
            expert_action=np.stack([i["expert_action"] if known else np.full(3, -1) for i in infos]),
            reward=np.array(ep["rewards"], dtype=np.float32),
            tau=np.array([i["tau_star"] if known else -1 for i in infos]),
            terminal=terminal,
            is_expert=np.array(ep["expert"], dtype=bool),
        )
        extra = self._copies(episode) if self.cfg.augment.online and self.cfg.augment.copies > 0 else []
        for copy_or_original in (episode, *extra):
            self.buf.add_episode(**vars(copy_or_original))
        success = bool(infos[-1]["success"])
        successes.append(success)
        self.state.episode += 1
        row = {
            "phase": "online",
            "episode": self.state.episode,
            "env_steps": self.state.env_steps,
            "updates": self.state.updates,
            "seed": ep["seed"],
            "train_success": int(success),
            "return": sum(ep["rewards"]),
            "length": len(ep["actions"]),
            "eps": eps,
            **self._drain_losses(),
            "wall_s": self._elapsed(),
        }
        return row

    def _log_eval_and_checkpoint(self, row: dict) -> None:
        cfg, s = self.cfg, self.state
        if cfg.eval.every > 0 and s.episode % cfg.eval.every == 0:
            summary = self.evaluate(self.net, cfg.eval.episodes)
            row.update(eval_success=summary["pc_success"] / 100.0, eval_episodes=summary["n_episodes"])
            self._score_for_selection(row)
        self.run.append_metrics(row)
        if cfg.checkpoint_every > 0 and s.episode % cfg.checkpoint_every == 0:
            self._checkpoint()

    # ------------------------------------------------------------------ evaluation
    def evaluate(
        self, net: PixelQNetwork, episodes: int, policy: Policy | None = None, seed_start: int | None = None
    ) -> dict:
        """Greedy ``net`` (or ``policy``) on ``episodes`` seeds from ``seed_start`` (default: test seeds)."""
        import pixelds

        env = pixelds.make(self.cfg.task, **self.cfg.env.overrides())
        net.eval()
        start = self.cfg.eval.seed_start if seed_start is None else seed_start
        try:
            seeds = list(range(start, start + episodes))
            pol = policy or greedy_policy(net, self.device)
            return run_episodes(env, pol, seeds, gamma=self.cfg.algo.gamma)
        finally:
            net.train()
            env.close()

    def _log_eval_point(self, test: bool) -> None:
        """A metrics row outside an episode: test-seed success (``test``) and the selection score."""
        s = self.state
        row: dict = {"phase": "eval", "episode": s.episode, "env_steps": s.env_steps, "updates": s.updates}
        if test:
            summary = self.evaluate(self.net, self.cfg.eval.episodes)
            row.update(eval_success=summary["pc_success"] / 100, eval_episodes=summary["n_episodes"])
        self._score_for_selection(row)
        row["wall_s"] = self._elapsed()
        self.run.append_metrics(row)

    def _score_for_selection(self, row: dict) -> None:
        """Score the network on the selection seeds; keep a copy if the best so far (ties: the later)."""
        ev, s = self.cfg.eval, self.state
        if ev.valid_episodes <= 0 or self._scored_updates == s.updates:
            return
        net = self.net
        score = self.evaluate(net, ev.valid_episodes, seed_start=ev.valid_seed_start)["pc_success"] / 100.0
        row["valid_success"] = score
        self._scored_updates = s.updates
        if s.best_valid is None or score >= s.best_valid:
            s.best_valid, s.best_episode, s.best_updates = score, s.episode, s.updates
            self._best_net = copy.deepcopy(net).eval()

    def _final_eval(self) -> dict:
        """Test-seed evaluation of the reported network: the best on the selection seeds, else the last."""
        n = self.cfg.eval.final_episodes
        if n <= 0:
            return {"n_episodes": 0}
        net = self.net
        checkpoint = self.run.latest_checkpoint()
        reported = net if self._best_net is None else self._best_net
        summary = self.evaluate(reported, n)
        expert = self.evaluate(net, n, policy=expert_policy)
        summary["expert"] = {k: v for k, v in expert.items() if k != "episodes"}
        summary["task"] = self.cfg.task
        summary["checkpoint"] = str(checkpoint if self._best_net is None else checkpoint / "best")
        if self._best_net is not None:
            # When the last network is the selected one, its test score is already known.
            last = summary if self.state.best_updates == self.state.updates else self.evaluate(net, n)
            summary["selection"] = {
                "episode": self.state.best_episode,
                "updates": self.state.best_updates,
                "valid_success": self.state.best_valid,
                "valid_episodes": self.cfg.eval.valid_episodes,
                "valid_seed_start": self.cfg.eval.valid_seed_start,
                "last_pc_success": last["pc_success"],
                "last_checkpoint": str(checkpoint),
            }
        return summary


def train(cfg: TrainConfig, run_dir: str | Path, resume: bool = False, progress: bool = True) -> dict:
    return Trainer(cfg, run_dir, resume=resume, progress=progress).train()
