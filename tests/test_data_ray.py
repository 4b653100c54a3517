"""Ray backend: seed-range shards as Ray tasks on a local Ray started here, skipped when done."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pytest

from pixelds.data.generate import GenerateResult, generate
from pixelds.data.layout import DatasetPaths
from pixelds.data.ray_backend import plan_ranges, run_ray
from pixelds.data.shards import list_shards
from pixelds.data.spec import GenerationSpec

ray = pytest.importorskip("ray")

SPEC = GenerationSpec(task="block_stacking", env={"num_cubes": 3}, seed_start=500)
N = 6


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def _digest(root: Path) -> str:
    return json.loads((root / "meta/pixelds.json").read_text())["digest"]["value"]


def test_plan_is_deterministic_and_covers_the_need():
    assert plan_ranges(500, 10, 3) == [(500, 504), (504, 508), (508, 512)]
    assert plan_ranges(0, 5, 10) == [(0, 1), (1, 2), (2, 3), (3, 4), (4, 5)]


@pytest.mark.slow  # a real local Ray cluster rolling out shards: -m slow, which CI runs too
def test_ray_shards_skip_finished_ones_and_merge_to_the_local_result(local_ray, tmp_path):
    local = tmp_path / "local"
    generate(SPEC, N, local, workers=1, progress=False)
    root = tmp_path / "ray"
    paths = DatasetPaths(root)
    paths.root.mkdir()
    # A first run that stops after the shards (as if killed before merging) ...
    run_ray(paths, SPEC, N, SPEC.seed_start, 3, "local/x", None, False, GenerateResult(root, 0, 0))
    shards = list_shards(paths)
    assert [(s.seed_start, s.seed_stop) for s in shards] == plan_ranges(500, N, 3)
    # ... loses one shard; the rerun redoes only that one.
    stamps = {s.path: Path(s.path).stat().st_mtime_ns for s in shards}
    shutil.rmtree(shards[1].path)
    res = generate(SPEC, N, root, resume=True, backend="ray", shards=3, progress=False)
    assert res.new_frames == shards[1].frames  # only the missing shard was rolled out again
    assert all(not Path(p).exists() or Path(p).stat().st_mtime_ns == t for p, t in stamps.items())
    assert _digest(root) == _digest(local)
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    assert LeRobotDataset("local/x", root=root).num_episodes == N


def test_a_ray_task_that_fails_or_loses_its_worker_ends_the_run_in_one_line(local_ray, tmp_path, monkeypatch):
    import os

    import pixelds.data.ray_backend as ray_backend
    from pixelds.errors import PixeldsError

    def no_simulator(*args):  # a local function: Ray ships it by value, as it does the real task
        raise ModuleNotFoundError("No module named 'pybullet'")

    def dies(*args):
        os._exit(1)

    for body, says in ((no_simulator, "failed: ModuleNotFoundError: No module named 'pybullet'"),
                       (dies, "lost its worker 3 times")):  # fmt: skip
        monkeypatch.setattr(ray_backend, "roll_out_range", body)
        root = tmp_path / body.__name__
        with pytest.raises(PixeldsError, match=re.escape(says)) as err:
            generate(SPEC, N, root, backend="ray", shards=2, progress=False)
        assert "\n" not in str(err.value)
        assert not (root / "meta").exists()  # nothing half-written where a dataset would be
