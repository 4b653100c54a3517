"""The privileged expert: the cheapest-to-ground first step of a shortest plan."""

from __future__ import annotations

import numpy as np

from pixelds.expert.abstraction import AbstractState
from pixelds.expert.grounding import Grounder, Scene
from pixelds.expert.planner import Planner, apply


class Expert:
    """Chooses among all optimal intents the one whose pixel action has the most room.

    Several intents are usually optimal (which cube goes first, which neighbour to stand next to);
    they differ in how crowded the scene is where the fingers go. For a pick the expert also looks one
    step ahead, at the best place that will follow it, so it does not pick up a cube that then has
    nowhere good to go.
    """

    def __init__(self, planner: Planner, grounder: Grounder):
        self.planner = planner
        self.grounder = grounder

    def act(self, s: AbstractState, scene: Scene) -> np.ndarray | None:
        """Pixel action ``[row, col, rot]``, or None when ``s`` is already the goal."""
        candidates = self.planner.optimal_intents(s)
        if not candidates:
            return None
        best: tuple[np.ndarray, float] | None = None
        for intent in candidates:
            if intent[0] == "pick":
                action, cost, hand = self.grounder.ground_pick(intent[1], scene)
                if len(candidates) > 1:
                    after = Scene(
                        scene.states, hand, scene.heightmap_without(intent[1]), scene.heightmap_without
                    )
                    follow = self.planner.optimal_intents(apply(s, intent))
                    cost += min(self.grounder.ground_place(nxt, after, hand)[1] for nxt in follow)
            else:
                assert scene.hand is not None
                action, cost = self.grounder.ground_place(intent, scene, scene.hand)
            if best is None or cost < best[1] - 1e-9:
                best = (action, cost)
        assert best is not None
        return best[0]
