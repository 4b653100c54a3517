"""Expert quality over 500 fresh seeds per task (slow: about 3 minutes; run with ``-m slow``)."""

import pytest

import pixelds
from pixelds.expert.stats import expert_stats
from pixelds.tasks.catalog import TASKS


@pytest.mark.slow
@pytest.mark.parametrize("task", list(TASKS))
def test_expert_success_and_tau_countdown_over_500_episodes(task):
    env = pixelds.make(task)
    stats = expert_stats(env, range(200_000, 200_500))
    env.close()
    assert stats.success_rate >= 0.99
    assert stats.countdown_rate >= 0.999
    assert stats.reset_rate >= 0.99
