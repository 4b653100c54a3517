"""Expert rollouts with the checks every dataset relies on: success, tau* countdown, tau* at reset."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class ExpertStats:
    task: str
    episodes: int
    successes: int
    steps: int
    countdown_ok: int  # states of successful episodes whose tau* equals the steps actually left
    countdown_states: int
    reset_ok: int  # episodes whose tau* at reset equals the task's typical optimum

    @property
    def success_rate(self) -> float:
        return self.successes / max(self.episodes, 1)

    @property
    def countdown_rate(self) -> float:
        return self.countdown_ok / max(self.countdown_states, 1)

    @property
    def reset_rate(self) -> float:
        return self.reset_ok / max(self.episodes, 1)


def expert_stats(env, seeds) -> ExpertStats:
    """Follow the expert from each seed to the end of its episode."""
    stats = ExpertStats(env.task.name, 0, 0, 0, 0, 0, 0)
    for seed in seeds:
        obs, info = env.reset(seed=seed)
        stats.episodes += 1
        stats.reset_ok += info["tau_star"] == env.task.optimal_steps
        taus = [info["tau_star"]]
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(info["expert_action"])
            taus.append(info["tau_star"])
            stats.steps += 1
            done = terminated or truncated
        if info["success"]:
            stats.successes += 1
            n = len(taus) - 1
            stats.countdown_ok += sum(t == n - i for i, t in enumerate(taus))
            stats.countdown_states += len(taus)
    return stats
