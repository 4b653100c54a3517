"""One trainer loop for every algorithm: pre-fill, offline pretraining, online fine-tuning, evaluation.

Each phase is a short loop over parts that do one job: the replay buffer pre-filled from the config's
datasets (:func:`~pixelds.learning.prefill.build_buffer`, generating a dataset first where it has a
``generate`` section), ``pretrain.updates`` offline updates of the :class:`~pixelds.learning.learner.
Learner` (with ``pretrain.algo`` or the main algorithm), ``online.episodes`` episodes of an
:class:`~pixelds.learning.collector.OnlineCollector` with ``updates_per_step`` updates per environment
step, and held-out evaluation (every ``eval.every`` episodes and at the end, ``eval_info.json``) by one
:class:`~pixelds.learning.evaluate.Evaluator`, with the reported network chosen on selection seeds by a
:class:`~pixelds.learning.evaluate.Selection`. Checkpoints (:class:`~pixelds.learning.run_dir.RunDir`)
let ``resume=True`` continue a killed run from its last intact checkpoint.
"""

from __future__ import annotations

import time
from dataclasses import asdict
from functools import partial
from pathlib import Path

import numpy as np
import torch

from pixelds.errors import PixeldsError
from pixelds.learning.batches import Augmenter, sample_batch
from pixelds.learning.collector import EnvPool, EpisodeStore, OnlineCollector, query_report
from pixelds.learning.config import TrainConfig, update_settings
from pixelds.learning.datasets import prepare_datasets
from pixelds.learning.evaluate import Evaluator, Selection, final_evaluation
from pixelds.learning.learner import Learner, LossLog, configure_torch, resolve_device
from pixelds.learning.network_source import resolve_init
from pixelds.learning.policy import resolve_exploration, select_actions
from pixelds.learning.prefill import build_buffer
from pixelds.learning.run_dir import Checkpoint, RunDir, TrainerState, find_network, note
from pixelds.learning.schedules import linear_schedule, online_lr, pretrain_lr
from pixelds.policies.publish import save_lerobot_policy


class Trainer:
    def __init__(self, cfg: TrainConfig, run_dir: str | Path, resume: bool = False, progress: bool = True):
        self.cfg, self.run, self.resume, self.progress = cfg, RunDir(run_dir), resume, progress
        self.device = resolve_device(cfg.device)
        self.exploration = resolve_exploration(cfg)
        self.pretrain_settings = update_settings(cfg, "pretrain")
        self.online_settings = update_settings(cfg, "online")
        self.state = TrainerState()
        self.rng = np.random.default_rng(cfg.seed)  # exploration
        configure_torch(cfg.seed, cfg.threads)
        self.augmenter = Augmenter(cfg.augment, cfg.env, cfg.seed)
        self.learner = Learner(cfg, self.device)
        self.evaluator = Evaluator(cfg.task, cfg.env.overrides(), self.device, cfg.algo.gamma)
        self.selection = Selection(self.evaluator, cfg.eval.valid_episodes, cfg.eval.valid_seed_start)
        self.buf = None  # built in train(), once the datasets exist (they set its size)
        self.demo_queries = 0  # demonstration states pre-filled (each an expert query when recorded)
        self._losses = LossLog()
        self._wall0 = -time.perf_counter()

    def train(self) -> dict:
        with self.run.lock():
            return self._train()

    def _train(self) -> dict:
        cfg = self.cfg
        self.run.prepare(cfg, self.resume)
        t0 = time.perf_counter()
        # A resumed run has its weights; a fresh one finds its init network before generating datasets.
        init = resolve_init(cfg.init) if cfg.init and not self.run.latest_checkpoint() else None
        roots = prepare_datasets(cfg, self.progress)
        self.buf, prefill_report = build_buffer(cfg, roots, self.augmenter.copies)
        self.demo_queries = sum(src["transitions"] for src in prefill_report.get("sources", []))
        self.store = EpisodeStore(self.buf, self.augmenter, cfg, self.online_settings)
        resumed = self.resume and self._restore()
        if self.resume and not resumed:
            self.run.reset_metrics()  # killed before its first checkpoint: it starts over
        if init is not None and not resumed:
            self.learner.load_init(init)
        s = self.state
        # wall_s counts on from the checkpoint's: monotone across resumes (time lost to a kill after the
        # last checkpoint is not counted, as its metrics rows are dropped too).
        self._wall0 = s.wall_s - t0
        if s.phase == "pretrain":
            self._pretrain()
            self.learner.start_average()
            if cfg.eval.every > 0 and cfg.online.episodes > 0:
                self._log_eval_point(test=True)  # the curve's first point: before online
            s.phase = "online"
            self._checkpoint()
        if s.phase == "online":
            if cfg.online.episodes > s.episode:
                self._online()
            if self.selection.enabled and self.selection.scored_updates != s.updates:
                # Updates after the last evaluation made a network no evaluation has seen: the last one.
                self._log_eval_point(test=False)
            s.phase = "done"
            self._checkpoint()
        net, checkpoint = self.learner.policy, self.run.latest_checkpoint()
        last = "ema" if self.learner.ema is not None else "last"
        result = final_evaluation(self.evaluator, cfg, net, self.selection, self.state, checkpoint, last)
        result.update(prefill=prefill_report, resumed=resumed, state=asdict(s), wall_s=self._elapsed())
        result["expert_queries"] = query_report(self.demo_queries, s.online_queries)
        self.run.write_json("eval_info.json", result)
        # The run folder is also a LeRobot policy folder of the network it reports (lerobot-eval).
        save_lerobot_policy(find_network(self.run.root, warn=False), self.run.root, cfg.task)
        return result

    def _pretrain(self) -> None:
        from tqdm import tqdm

        cfg, s, total = self.cfg, self.state, self.cfg.pretrain.updates
        if total <= 0:
            return
        if len(self.buf) == 0:
            raise PixeldsError("pretrain.updates > 0 but the buffer is empty: list datasets to pre-fill from")
        bar = tqdm(total=total, initial=s.pretrain_updates, desc="pretrain", disable=not self.progress)
        log_every = max(1, min(100, total // 20))
        self.learner.net.train()
        while s.pretrain_updates < total:
            self.learner.set_lr(pretrain_lr(cfg, s.pretrain_updates))
            self._update(self.pretrain_settings, online=False)
            s.pretrain_updates += 1
            bar.update(1)
            done = s.pretrain_updates
            if done % log_every == 0 or done == total:
                losses = self._losses.drain()
                bar.set_postfix(loss=f"{losses.get('loss', 0):.4f}", refresh=False)
                self.run.append_metrics({**self._row("pretrain"), **losses, "wall_s": self._elapsed()})
            select, every = cfg.pretrain.select_every, cfg.pretrain.checkpoint_every
            if select > 0 and (done % select == 0 or done == total):
                self._log_eval_point(test=False)  # before any checkpoint here, so a resume keeps its score
            if every > 0 and done % every == 0 and done < total:
                self._checkpoint()  # the one at the end follows in train()
        bar.close()
        self.learner.set_lr(online_lr(cfg, s.episode))

    def _online(self) -> None:
        from tqdm import tqdm

        cfg, on, s = self.cfg, self.cfg.online, self.state
        pool = EnvPool(cfg.task, cfg.env.overrides(), on.workers)
        collector = OnlineCollector(pool, on.seed_start, s.episode, on.episodes, on.expert_access)
        bar = tqdm(total=on.episodes, initial=s.episode, desc="online", unit="ep", disable=not self.progress)
        pending, successes = 0.0, []
        try:
            while s.episode < on.episodes:
                eps = linear_schedule(s.episode, on.eps_start, on.eps_end, on.eps_episodes)
                stepped, finished = collector.step(partial(self._act, eps=eps))
                if not stepped:
                    break
                s.env_steps += stepped
                for episode, terminal in finished:
                    successes.append(self._store_episode(episode, terminal))
                    bar.update(1)
                    bar.set_postfix(
                        success=f"{np.mean(successes[-50:]):.2f}", eps=f"{eps:.2f}", refresh=False
                    )
                    self._log_episode(episode, eps, successes[-1])
                pending += on.updates_per_step * stepped
                self.learner.set_lr(online_lr(cfg, s.episode))
                while pending >= 1 and len(self.buf) > 0:
                    self._update(self.online_settings, online=True)
                    pending -= 1
        finally:
            pool.close()
            bar.close()

    def _act(self, obs: list[dict], experts: list, eps: float):
        net, on = self.learner.policy, self.cfg.online
        training = net.training  # the trained weights go back to training; an average stays in eval
        net.eval()
        actions = select_actions(net, obs, experts, self.exploration, eps, on.noise_c, self.rng, self.device,
                                 temperature=self.online_settings.temperature)  # fmt: skip
        net.train(training)
        return actions

    def _update(self, settings, online: bool) -> None:
        batch, tensors = sample_batch(self.buf, self.augmenter, settings, online, self.device)
        terms, errors = self.learner.update(tensors, settings)
        if online:
            self.learner.update_average()
        self.buf.update_priorities(batch.index, errors.cpu().numpy())
        self.state.updates = self.learner.updates
        self._losses.add(terms)

    def _store_episode(self, ep: dict, terminal: bool) -> bool:
        """Store a finished online episode and count its expert queries; whether it succeeded."""
        self.state.online_queries += self.store.add(ep, terminal)
        self.state.episode += 1
        return bool(ep["info"][-1]["success"])

    def _log_episode(self, ep: dict, eps: float, success: bool) -> None:
        """The episode's metrics row (with a test evaluation every eval.every), then a checkpoint when due."""
        cfg, s = self.cfg, self.state
        row = {**self._row("online"), "seed": ep["seed"], "train_success": int(success),
               "return": sum(ep["rewards"]), "length": len(ep["actions"]), "eps": eps, **self._losses.drain(),
               "wall_s": self._elapsed()}  # fmt: skip
        if cfg.eval.every > 0 and s.episode % cfg.eval.every == 0:
            self._score(row, test=True)
        self.run.append_metrics(row)
        if cfg.checkpoint_every > 0 and s.episode % cfg.checkpoint_every == 0:
            self._checkpoint()

    def _log_eval_point(self, test: bool) -> None:
        """A metrics row outside an episode: test-seed success (``test``) and the selection score."""
        row = self._row("eval")
        self._score(row, test)
        self.run.append_metrics({**row, "wall_s": self._elapsed()})

    def _score(self, row: dict, test: bool) -> None:
        """Test-seed success into ``row`` (``test``), with the network scored kept in RUN/curve/ (checkpoints
        are pruned; a point can then be scored again on more seeds), and the selection score where due."""
        if test:
            ev = self.cfg.eval
            summary = self.evaluator.run(self.learner.policy, ev.seed_start, ev.episodes)
            row.update(eval_success=summary["pc_success"] / 100, eval_episodes=summary["n_episodes"])
            s = self.state
            self.run.keep_curve_network(self.learner.policy, s.updates, s.episode, self._facts())
        row["valid_success"] = self.selection.consider(self.learner.policy, self.state)

    def _checkpoint(self) -> None:
        self.state.wall_s = self._elapsed()
        learner, cfg, rng = self.learner, self.cfg, self.rng.bit_generator.state
        self.run.write_checkpoint(Checkpoint(
            self.state, learner.net, learner.opt.state_dict(), torch.get_rng_state(), rng,
            self.augmenter.rng.bit_generator.state,
            target=learner.target, best=self.selection.best,
            ema=learner.ema if self.state.phase != "pretrain" else None,  # it starts with the online phase
            buffer=self.buf.state_dict() if cfg.save_buffer else None,
            facts=self._facts(),
        ))  # fmt: skip

    def _facts(self) -> dict:
        """What a saved network's config.json says about where it acts."""
        return {"task": self.cfg.task, "env": self.cfg.env.overrides(), "run": self.cfg.name}

    def _restore(self) -> bool:
        learner = self.learner
        ckpt = self.run.restore_checkpoint(learner.net, learner.target, learner.ema)
        if ckpt is None:
            return False
        if learner.ema is not None and ckpt.ema is None:
            # Written before online.ema was set (a fork of an earlier run): the average starts here.
            learner.start_average()
        learner.opt.load_state_dict(ckpt.optimizer)
        torch.set_rng_state(ckpt.torch_rng)
        self.state, learner.updates = ckpt.state, ckpt.state.updates
        self.selection.best = ckpt.best
        self.rng.bit_generator.state = ckpt.numpy_rng
        self.augmenter.rng.bit_generator.state = ckpt.augment_rng
        if ckpt.buffer is not None:
            self.buf.load_state_dict(ckpt.buffer)
        elif ckpt.state.episode > 0:
            note(
                f"{self.run.root}: resuming at online episode {ckpt.state.episode} without a saved "
                "buffer (save_buffer: false when it was written): the online transitions before it are lost"
            )
        self.run.truncate_metrics(self.state.updates, self.state.episode)
        return True

    def _row(self, phase: str) -> dict:
        s = self.state
        return {"phase": phase, "episode": s.episode, "env_steps": s.env_steps, "updates": s.updates,
                "expert_queries": self.demo_queries + s.online_queries}  # fmt: skip

    def _elapsed(self) -> float:
        return time.perf_counter() + self._wall0


def train(cfg: TrainConfig, run_dir: str | Path, resume: bool = False, progress: bool = True) -> dict:
    return Trainer(cfg, run_dir, resume=resume, progress=progress).train()
