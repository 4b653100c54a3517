"""The training configuration (what a recipe file holds), as typed dataclasses.

Loaded with :func:`pixelds.typed_config.from_dict`, so an unknown key or a wrong type anywhere is
an error naming its key path. Defaults follow the thesis (4.3.1) where it gives a value: Adam lr 5e-6,
gamma 0.5, batch 32 for DQN variants and 16 for the others, buffer 100k, eps 0.5 -> 0.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from pixelds.env.action_space import ActionSpace
from pixelds.env.config import EnvConfig
from pixelds.env.seeds import EVAL_SEED_START, ONLINE_SEED_START, SEED_LIMIT, SELECTION_SEED_START
from pixelds.learning.networks import NetworkConfig, UNetConfig
from pixelds.typed_config import ConfigError, bounded, check_bounds


@dataclass(frozen=True)
class GenerateSection:
    """How to make a dataset that does not exist yet (``pixelds generate`` options)."""

    episodes: int = bounded(50, ge=1)
    seed_start: int = bounded(0, ge=0)
    workers: int = bounded(2, ge=1)
    keep_failures: bool = False


@dataclass(frozen=True)
class DatasetSection:
    """One dataset to pre-fill the buffer from: a local folder or a Hub repo id."""

    path: str = ""
    generate: GenerateSection | None = None
    max_episodes: int | None = bounded(None, ge=1)  # use at most this many of the split's episodes
    # Which of the dataset's episodes to pre-fill from: its train split, or all of them (its valid split is
    # for scoring imitation on unseen expert states; a run scored on held-out seeds can learn from it).
    split: str = "train"
    permanent: bool = True  # expert transitions never evicted by online data


@dataclass(frozen=True)
class AlgoSection:
    name: str = "adet_qstar"
    lr: float = bounded(5e-6, gt=0)
    gamma: float = bounded(0.5, ge=0, le=1)
    batch_size: int | None = bounded(None, ge=1)  # None: 32 for DQN variants, 16 for the others (thesis)
    target_update: int = bounded(100, ge=1)  # updates between target-network syncs
    ce_weight: float = bounded(0.1, ge=0)  # ADET w: weight of the imitation term
    temperature: float | None = bounded(
        None, gt=0
    )  # cross-entropy softmax temperature (None: the algorithm's own)
    margin: float = bounded(0.1, ge=0)  # DQfD / SDQfD margin
    expert_fraction: float | None = bounded(
        None, ge=0, le=1
    )  # share of expert transitions per batch (None: the algorithm's)
    grad_clip: float = bounded(10.0, ge=0)  # 0: no clipping
    # Weight of the stage head's tau* regression (needs network.stage_head), added to every update's loss.
    stage_weight: float = bounded(0.0, ge=0)


@dataclass(frozen=True)
class AugmentSection:
    """SE(2) copies of episodes (pixelds/learning/augment.py): scene rotated by k * pi / R and shifted."""

    copies: int = bounded(
        0, ge=0
    )  # transformed copies per demonstration episode (the published default is 9)
    max_shift: int = bounded(10, ge=0)  # largest shift in pixels along each axis
    online: bool = False  # also store copies of every online episode
    # Move every sampled transition by a fresh random transform at every update (state and next state
    # together), on top of any stored copies: each update sees new scenes at no memory cost.
    per_batch: bool = False
    # The same, in online updates only: pretraining sees the stored copies as they are, the learner's own
    # transitions get moved.
    per_batch_online: bool = False
    # Probability that a sampled pick transition has its free objects (in no relation, away from the
    # actions) moved elsewhere on the table, before any transform (pixelds/learning/relayout.py): new
    # layouts with the same tau*, where the expert's pick still makes progress. 0: off.
    relayout: float = bounded(0.0, ge=0, le=1)
    # Also place transitions whose in-hand image shows the held object alone, with the same probability.
    relayout_places: bool = False


@dataclass(frozen=True)
class BufferSection:
    capacity: int = bounded(100_000, ge=1)
    prioritized: bool = False


@dataclass(frozen=True)
class PretrainSection:
    updates: int = bounded(0, ge=0)  # offline updates on the pre-filled buffer before any online episode
    algo: str | None = None  # None: the main algorithm; e.g. "bc" for behaviour-cloning pretraining
    lr: float | None = bounded(None, gt=0)
    # Offline updates between checkpoints (0: only at the end). Thesis-scale pretraining is thousands of
    # updates; a kill loses at most this many. Cheap: the buffer compresses to about 250 bytes a stored state.
    checkpoint_every: int = bounded(200, ge=0)
    # Learning rate ramped linearly from lr / warmup to lr over the first ``warmup`` updates: early Adam
    # steps at the full rate, on second-moment estimates from a few batches, can blow a fresh Q map up.
    warmup: int = bounded(0, ge=0)
    # Learning rate annealed linearly from its warmed-up value at update ``warmup`` toward this, reached
    # after the last update (None: held). Behaviour cloning at a constant rate ends on a noisier arg-max.
    lr_end: float | None = bounded(None, ge=0)
    # > 0 (with eval.valid_episodes): score the network on the selection seeds every this many updates and
    # after the last, and report the best. It pays only where networks differ by more than the selection
    # seeds' noise, not once behaviour cloning has converged.
    select_every: int = bounded(0, ge=0)


@dataclass(frozen=True)
class OnlineSection:
    episodes: int = bounded(0, ge=0)
    workers: int = bounded(1, ge=0)  # simulator processes collecting in parallel (thesis: 5; 0: in this one)
    updates_per_step: float = bounded(1.0, ge=0)  # gradient updates per environment step
    expert_access: bool = True  # live expert (actions, tau*) for guidance, labels and Q* targets
    exploration: str = "auto"  # auto (the algorithm's), noise, sample, guided or none
    eps_start: float = bounded(0.5, ge=0, le=1)
    eps_end: float = bounded(0.0, ge=0, le=1)
    eps_episodes: int = bounded(10_000, ge=0)
    noise_c: float = bounded(0.1, ge=0)  # Gaussian exploration noise N(0, (c * eps)^2) on the Q map
    # First training-episode seed (past any dataset's seeds, below the held-out ones).
    seed_start: int = bounded(ONLINE_SEED_START, ge=0)
    # Learning rate annealed linearly from algo.lr at online episode 0 to this at the last (None: held at
    # algo.lr). Late online updates at the full rate keep moving a good network's arg-max.
    lr_end: float | None = bounded(None, ge=0)
    # Successful online episodes become demonstrations (their own actions the labels) for the imitation
    # term: learning from the task's reward alone, which says only which episodes reached the goal.
    self_imitation: bool = False
    # With the live expert: a visited state whose own action made a shortest plan's progress (tau* fell
    # by one) keeps that action as its label, the others get the expert's. Several actions are often
    # optimal (which cube first, which side), and a label that swaps a working action for the expert's
    # choice pulls the network between plans.
    keep_optimal_actions: bool = False
    # > 0: a moving average of the weights, updated after every online update with this decay (0.995
    # averages about the last 200), is what acts, is evaluated and is reported; the trained weights go
    # on learning underneath. Averaging the iterates takes out the noise of full-rate steps that knocks
    # a behaviour-cloning network (annealed to a low rate) off its minimum early online.
    ema: float = bounded(0.0, ge=0, lt=1)


@dataclass(frozen=True)
class EvalSection:
    every: int = bounded(0, ge=0)  # evaluate every this many online episodes (0: only at the end)
    episodes: int = bounded(20, ge=1)
    final_episodes: int = bounded(100, ge=0)  # 0: no final test
    # Held-out test seeds, never a dataset's or a training episode's.
    seed_start: int = bounded(EVAL_SEED_START, ge=EVAL_SEED_START, lt=SEED_LIMIT)
    # > 0: at every evaluation also score the network on this many selection seeds, keep the best one,
    # and report (and test on seed_start...) that network instead of the last (the last is reported too).
    valid_episodes: int = bounded(0, ge=0)
    valid_seed_start: int = SELECTION_SEED_START


@dataclass(frozen=True)
class VariantSection:
    """One arm of a comparison: a name and dotted overrides applied on top of the recipe."""

    name: str = ""
    overrides: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class TrainConfig:
    name: str = "run"
    seed: int = bounded(0, ge=0)
    device: str = "cpu"
    # Torch CPU threads (None: torch's default; sweeps set 1 per parallel run).
    threads: int | None = bounded(None, ge=1)
    task: str = "block_stacking"
    env: EnvConfig = field(default_factory=EnvConfig)
    # The network's action space (pixels, rotations, in-hand size) is the env's, filled in here.
    network: NetworkConfig = field(default_factory=UNetConfig)
    # Start from this network (a run folder, a checkpoint, a network folder or a Hub model id; same arch
    # and sizes) instead of a fresh one, e.g. to fine-tune one pretrained network in several ways.
    init: str = ""
    algo: AlgoSection = field(default_factory=AlgoSection)
    datasets: list[DatasetSection] = field(default_factory=list)
    buffer: BufferSection = field(default_factory=BufferSection)
    augment: AugmentSection = field(default_factory=AugmentSection)
    pretrain: PretrainSection = field(default_factory=PretrainSection)
    online: OnlineSection = field(default_factory=OnlineSection)
    eval: EvalSection = field(default_factory=EvalSection)
    checkpoint_every: int = bounded(100, ge=0)  # online episodes between checkpoints
    # The replay buffer's written slots in checkpoints too, so a resume keeps the online transitions (a
    # no-expert or DAgger run learns from them); false: smaller checkpoints, a resume restarts the buffer.
    save_buffer: bool = True
    seeds: list[int] = field(default_factory=list)  # for sweeps: repeat the run with these seeds
    variants: list[VariantSection] = field(default_factory=list)  # for sweeps: arms to compare

    def __post_init__(self) -> None:
        check_bounds(self)
        env = self.env
        try:
            env.task_spec(self.task)  # the task and its options, before a run folder or dataset is made
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
        given = self.network.action_space
        if given not in (env.action_space, ActionSpace()):
            raise ConfigError(f"network: action space {given} differs from env's {env.action_space}")
        try:
            net = self.network.with_action_space(env.action_space)
        except ValueError as exc:
            raise ConfigError(f"network: {exc}") from None
        object.__setattr__(self, "network", net)
        from pixelds.learning.algorithms import ALGORITHMS

        for key, name in (("algo.name", self.algo.name), ("pretrain.algo", self.pretrain.algo)):
            if name is not None and name not in ALGORITHMS:
                raise ConfigError(f"{key}: unknown algorithm {name!r}; valid: {', '.join(ALGORITHMS)}")
        if self.algo.stage_weight > 0 and not getattr(net, "stage_head", False):
            raise ConfigError("algo.stage_weight: needs network.stage_head: true (an equi_unet head)")
        if self.pretrain.lr_end is not None and 0 < self.pretrain.updates <= self.pretrain.warmup:
            raise ConfigError(
                "pretrain.lr_end: needs pretrain.updates > pretrain.warmup (no updates to anneal)"
            )
        if self.online.exploration not in ("auto", "noise", "sample", "guided", "none"):
            raise ConfigError("online.exploration: must be auto, noise, sample, guided or none")
        if self.online.self_imitation and ALGORITHMS[self.algo.name].imitation is None:
            raise ConfigError(
                f"online.self_imitation: algorithm {self.algo.name} has no imitation term to learn "
                "from successful episodes; pick bc, sdqfd, adet or adet_qstar"
            )
        if self.online.keep_optimal_actions and not self.online.expert_access:
            raise ConfigError(
                "online.keep_optimal_actions: needs online.expert_access (tau* tells the optimal actions)"
            )
        if self.device not in ("cpu", "cuda", "auto") and not self.device.startswith("cuda:"):
            raise ConfigError(f"device: expected cpu, cuda, cuda:N or auto, got {self.device!r}")
        for i, ds in enumerate(self.datasets):
            if not ds.path:
                raise ConfigError(f"datasets[{i}].path: required")
            if ds.split not in ("train", "all"):
                raise ConfigError(f"datasets[{i}].split: must be train or all, got {ds.split!r}")
        on, ev, pre = self.online, self.eval, self.pretrain
        if on.episodes > 0 and on.seed_start + on.episodes > EVAL_SEED_START:
            raise ConfigError(
                f"online.seed_start: training episodes from seed {on.seed_start:,} would reach the held-out "
                f"seeds (>= {EVAL_SEED_START:,}); a recipe's --seed S starts them at "
                f"{ONLINE_SEED_START:,} + S * 1,000,000"
            )
        if ev.seed_start + max(ev.episodes, ev.final_episodes) > SEED_LIMIT:
            raise ConfigError(f"eval.seed_start: the test seeds must stay below {SEED_LIMIT:,}")
        if pre.select_every > 0 and (ev.valid_episodes <= 0 or pre.updates <= 0):
            raise ConfigError(
                "pretrain.select_every: needs eval.valid_episodes > 0 (the selection seeds) and "
                "pretrain.updates > 0"
            )
        if ev.valid_episodes > 0:
            online_scored = ev.every > 0 and self.online.episodes > 0
            if not online_scored and pre.select_every <= 0:
                raise ConfigError(
                    "eval.valid_episodes: needs eval.every > 0 and online.episodes > 0 (networks are "
                    "scored after pretraining and every eval.every online episodes), or "
                    "pretrain.select_every > 0 (scored every so many pretraining updates)"
                )
            test_stop = ev.seed_start + max(ev.episodes, ev.final_episodes)
            valid_stop = ev.valid_seed_start + ev.valid_episodes
            overlap = ev.valid_seed_start < test_stop and ev.seed_start < valid_stop
            if ev.valid_seed_start < EVAL_SEED_START or valid_stop > SEED_LIMIT or overlap:
                raise ConfigError(
                    f"eval.valid_seed_start: selection seeds [{ev.valid_seed_start}, {valid_stop}) must be "
                    f"held-out seeds in [{EVAL_SEED_START}, {SEED_LIMIT}) apart from the test seeds "
                    f"[{ev.seed_start}, {test_stop})"
                )


@dataclass(frozen=True)
class UpdateSettings:
    """Every hyper-parameter of one phase's gradient updates, resolved once from the config: where the
    config leaves one unset (None), the phase algorithm's own value."""

    algo: str
    batch_size: int
    expert_fraction: float | None  # share of expert transitions per batch (None: sampled uniformly)
    temperature: float
    gamma: float
    ce_weight: float
    margin: float
    stage_weight: float
    grad_clip: float
    target_update: int


def update_settings(cfg: TrainConfig, phase: str) -> UpdateSettings:
    """The update settings of ``phase`` ("pretrain" or "online"): pretraining may use another algorithm."""
    from pixelds.learning.algorithms import ALGORITHMS

    if phase not in ("pretrain", "online"):
        raise ValueError(f"phase: pretrain or online, not {phase!r}")
    name = (cfg.pretrain.algo or cfg.algo.name) if phase == "pretrain" else cfg.algo.name
    algo, a = ALGORITHMS[name], cfg.algo
    return UpdateSettings(
        algo=name,
        batch_size=a.batch_size or (32 if algo.dqn_family else 16),
        expert_fraction=a.expert_fraction if a.expert_fraction is not None else algo.expert_fraction,
        temperature=a.temperature if a.temperature is not None else algo.temperature,
        gamma=a.gamma,
        ce_weight=a.ce_weight,
        margin=a.margin,
        stage_weight=a.stage_weight,
        grad_clip=a.grad_clip,
        target_update=a.target_update,
    )
