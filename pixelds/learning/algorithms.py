"""The algorithms of thesis table 5.1 (plus SDQfD and BC) as named combinations of loss terms.

An algorithm is a value term (TD with a target network, Q* regression on gamma ** tau*, or none), an
imitation term (cross-entropy over the whole action map, or a large margin, or none) applied to expert
samples or to every labelled sample, an exploration rule, and a minibatch expert fraction. One trainer
runs them all through :func:`compute_loss`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import torch

from pixelds.learning import losses

if TYPE_CHECKING:
    from pixelds.learning.networks import PixelQNetwork


@dataclass(frozen=True)
class Algorithm:
    name: str
    summary: str
    value: str | None = None  # "td" | "qstar" | None
    imitation: str | None = None  # "ce" | "sdqfd" | None
    # Which samples the imitation term sees: "expert" (the executed action was the expert's) or
    # "labelled" (any sample with an expert label, e.g. the learner's own states under DAgger).
    imitation_on: str = "expert"
    exploration: str = "noise"  # "noise" (thesis Alg. 6) | "guided" (eq. 3.11) | "none"
    expert_fraction: float | None = None  # share of expert transitions in each minibatch (None: uniform)
    dqn_family: bool = False  # thesis batch size 32 (DQN variants) or 16 (the others)
    # Softmax temperature of the cross-entropy (algo.temperature overrides it). Beside a value term whose
    # targets lie in [0, 1], the map-wide softmax over |A| = 64,800 actions needs the expert's logit about
    # ln|A| = 11 above the rest; at temperature 1 only Q values far outside [0, 1] achieve that, and the two
    # terms pull the map apart. At about 1 / ln|A| both fit on the same scale.
    temperature: float = 1.0

    @property
    def uses_target_network(self) -> bool:
        return self.value == "td"

    def online_needs(self, exploration: str) -> list[str]:
        """What online training with this algorithm needs from a live expert."""
        needs = []
        if self.value == "qstar":
            needs.append("tau* of the visited states (Q* targets)")
        if exploration == "guided":
            needs.append("expert actions for guided exploration")
        if self.imitation_on == "labelled":
            needs.append("expert labels for the visited states")
        return needs


ALGORITHMS: dict[str, Algorithm] = {
    a.name: a
    for a in (
        Algorithm("dqn", "DQN: Huber TD with a target network", value="td", dqn_family=True),
        Algorithm("dqn_qstar", "DQN regressing on gamma**tau*", value="qstar", dqn_family=True),
        Algorithm(
            "dqn_guided",
            "DQN with expert-guided exploration",
            value="td",
            exploration="guided",
            dqn_family=True,
        ),
        Algorithm(
            "dqn_qstar_guided",
            "DQN+Q* with guided exploration",
            value="qstar",
            exploration="guided",
            dqn_family=True,
        ),
        Algorithm(
            "dagger",
            "modified DAgger: cross-entropy of every visited state against the expert's action",
            imitation="ce",
            imitation_on="labelled",
            exploration="guided",
        ),
        Algorithm(
            "adet",
            "modified ADET: TD + w * tempered cross-entropy on expert samples, half-expert batches",
            value="td",
            imitation="ce",
            exploration="guided",
            expert_fraction=0.5,
            temperature=0.1,
        ),
        Algorithm(
            "adet_qstar",
            "ADET with the Q* value term",
            value="qstar",
            imitation="ce",
            exploration="guided",
            expert_fraction=0.5,
            temperature=0.1,
        ),
        Algorithm(
            "sdqfd",
            "DQfD-style TD + strict large-margin loss on expert samples",
            value="td",
            imitation="sdqfd",
            expert_fraction=0.5,
            dqn_family=True,
        ),
        Algorithm("bc", "behaviour cloning on expert samples", imitation="ce", exploration="none"),
    )
}


@dataclass
class TensorBatch:
    depth: torch.Tensor
    in_hand: torch.Tensor
    holding: torch.Tensor
    action: torch.Tensor
    expert_action: torch.Tensor
    reward: torch.Tensor
    done: torch.Tensor
    tau: torch.Tensor
    tau_next: torch.Tensor
    next_depth: torch.Tensor
    next_in_hand: torch.Tensor
    next_holding: torch.Tensor
    is_expert: torch.Tensor
    weight: torch.Tensor

    @classmethod
    def from_numpy(cls, batch, device: torch.device) -> TensorBatch:
        names = [f for f in cls.__dataclass_fields__]
        return cls(**{n: torch.as_tensor(getattr(batch, n), device=device) for n in names})


def compute_loss(
    algo: Algorithm,
    net: PixelQNetwork,
    target: PixelQNetwork | None,
    b: TensorBatch,
    gamma: float,
    ce_weight: float = 0.1,
    temperature: float = 1.0,
    margin: float = 0.1,
    stage_weight: float = 0.0,
) -> tuple[torch.Tensor, dict[str, float], torch.Tensor]:
    """Total loss, the logged terms, and per-sample value errors (for prioritised replay).

    ``stage_weight`` > 0 adds the stage head's regression of tau* (states with a known tau*), from the
    same forward pass, to any algorithm's loss.
    """
    terms: dict[str, float] = {}
    total = torch.zeros((), device=b.depth.device)
    need_map = algo.imitation is not None
    with_stage = stage_weight > 0
    stage = None
    if need_map:
        if with_stage:
            q_map, stage = net.q_all_and_stage(b.depth, b.in_hand, b.holding)
        else:
            q_map = net.q_all(b.depth, b.in_hand, b.holding)
        q_sa = q_map.flatten(1).gather(1, losses.flat_index(b.action, q_map)[:, None])[:, 0]
    else:
        q_map = None
        extra = {"with_stage": True} if with_stage else {}
        out = net.q_at(b.depth, b.in_hand, b.holding, b.action, **extra)
        q_sa, stage = out if with_stage else (out, None)
    errors = torch.zeros_like(q_sa)
    if algo.value == "td":
        with torch.no_grad():
            _, next_max = target.greedy(b.next_depth, b.next_in_hand, b.next_holding)
        per = losses.td_loss(q_sa, b.reward, b.done, next_max, gamma)
        errors = (q_sa - losses.td_target(b.reward, b.done, next_max, gamma)).detach()
    elif algo.value == "qstar":
        per = losses.qstar_loss(q_sa, b.tau_next, gamma)
        errors = (q_sa - losses.qstar_target(b.tau_next, gamma)).detach()
    if algo.value is not None:
        value = losses.masked_mean(per, weight=b.weight)
        terms[f"loss_{algo.value}"] = float(value.detach())
        total = total + value
    if algo.imitation is not None:
        labelled = (b.expert_action >= 0).all(dim=1)
        mask = labelled & b.is_expert if algo.imitation_on == "expert" else labelled
        safe = torch.where(labelled.unsqueeze(1), b.expert_action, torch.zeros_like(b.expert_action))
        if algo.imitation == "ce":
            per_im = losses.cross_entropy(q_map, safe, temperature)
        else:
            per_im = losses.sdqfd_margin(q_map, safe, margin)
        im = losses.masked_mean(per_im, mask)
        terms[f"loss_{algo.imitation}"] = float(im.detach())
        # Pure imitation (DAgger, BC) has no value term to weigh against: w applies to the mixes only.
        total = total + (im if algo.value is None else ce_weight * im)
    if stage is not None:
        st = losses.masked_mean(losses.stage_loss(stage, b.tau), b.tau >= 0)
        terms["loss_stage"] = float(st.detach())
        total = total + stage_weight * st
    terms["loss"] = float(total.detach())
    terms["q_mean"] = float(q_sa.detach().mean())
    return total, terms, errors
