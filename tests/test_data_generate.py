"""pixelds generate: loadable by stock tools, deterministic, crash-safe, strict about bad input."""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import pixelds
from pixelds.data.generate import generate
from pixelds.data.layout import DatasetPaths, writer_lock
from pixelds.data.spec import GenerationSpec
from pixelds.env.seeds import EVAL_SEED_START
from pixelds.errors import PixeldsError

SPEC = GenerationSpec(task="block_stacking", env={"num_cubes": 3}, seed_start=500)
N = 10


def _meta(root: Path) -> dict:
    return json.loads((root / "meta/pixelds.json").read_text())


@pytest.fixture(scope="module")
def baseline(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("data") / "baseline"
    generate(SPEC, N, root, workers=2, commit_every=4, progress=False)
    return root


def test_dataset_loads_with_lerobot_and_plain_parquet(baseline):
    import datasets
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset("local/block_stacking", root=baseline)
    meta = _meta(baseline)
    assert ds.num_episodes == N == meta["counts"]["episodes"]
    assert len(ds) == meta["counts"]["frames"]
    item = ds[0]
    # the pictures are depth-map images: (1, H, W) float32 metres, as LeRobot gives any 1-channel image
    assert tuple(item["observation.images.depth"].shape) == (1, 90, 90)
    assert tuple(item["observation.images.in_hand"].shape) == (1, 24, 24)
    assert str(item["observation.images.depth"].dtype) == "torch.float32"
    assert item["tau_star"].item() == 4 and item["episode_seed"].item() == 500
    plain = datasets.load_dataset("parquet", data_files=str(baseline / "data/*/*.parquet"), split="train")
    assert plain.num_rows == len(ds)
    assert np.asarray(plain[3]["observation.images.depth"]).shape == (90, 90)  # a PIL "F" image


def test_lerobot_aggregate_copies_our_frames_and_stops_at_its_rgb_statistics_check(baseline, tmp_path):
    """pixelds merges shards itself (pixelds/data/merge.py). With the pictures as depth-map images,
    lerobot's own aggregate_datasets copies the frames; lerobot 0.4.4 then refuses 1-channel image
    statistics, which 0.6+ accepts. Should this start to pass on 0.4.4, lerobot's merge can be compared
    with ours and used where it gives the same dataset."""
    from pixelds.data.lerobot_compat import SPLIT_API, lerobot_aggregate

    if not SPLIT_API:
        with pytest.raises(ValueError, match=r"must be \(3,1,1\)"):
            lerobot_aggregate([baseline, baseline], tmp_path / "merged")
        return
    lerobot_aggregate([baseline, baseline], tmp_path / "merged")
    info = json.loads((tmp_path / "merged/meta/info.json").read_text())
    assert info["total_frames"] == 2 * _meta(baseline)["counts"]["frames"]


def test_next_observation_is_retrievable_for_every_non_final_frame(baseline):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset(
        "local/block_stacking", root=baseline, delta_timestamps={"observation.images.depth": [0.0, 0.1]}
    )
    flat = LeRobotDataset("local/block_stacking", root=baseline)
    for i in range(len(flat)):
        item = ds[i]
        if item["is_last"].item():
            assert item["action"].tolist() == [-1, -1, -1]
            continue
        assert not item["observation.images.depth_is_pad"].any()
        nxt = item["observation.images.depth"][1].numpy()
        assert np.array_equal(nxt, flat[i + 1]["observation.images.depth"].numpy())
        assert flat[i + 1]["episode_index"] == flat[i]["episode_index"]


def test_each_episode_counts_tau_down_and_matches_its_seed(baseline):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset("local/block_stacking", root=baseline)
    meta = _meta(baseline)
    taus: dict[int, list[int]] = {}
    for i in range(len(ds)):
        item = ds[i]
        taus.setdefault(int(item["episode_index"]), []).append(int(item["tau_star"]))
        assert item["episode_seed"].item() == meta["seeds"]["kept"][int(item["episode_index"])]
    for t in taus.values():
        assert t == list(range(len(t) - 1, -1, -1))


def test_depth_round_trip_is_exact_to_0_1_mm(baseline):
    from pixelds.data.lerobot_compat import open_lerobot_dataset

    ds = open_lerobot_dataset("local/block_stacking", baseline)  # metres on every lerobot
    env = pixelds.make("block_stacking", num_cubes=3)
    obs, info = env.reset(seed=500)
    obs, *_ = env.step(info["expert_action"])
    stored = ds[1]["observation.images.depth"].numpy()[0]
    assert np.abs(stored - obs["depth"]).max() <= 0.5e-4 + 1e-7
    assert np.abs(ds[1]["observation.images.in_hand"].numpy()[0] - obs["in_hand"]).max() <= 0.5e-4 + 1e-7
    env.close()


def test_metadata_records_seeds_split_and_spec(baseline):
    meta = _meta(baseline)
    assert meta["seeds"]["kept"] == list(range(500, 500 + N))
    assert meta["generation"] == SPEC.to_dict()
    assert meta["seed_ranges"]["evaluation"][0] == EVAL_SEED_START
    assert sorted(meta["split"]["train_episodes"] + meta["split"]["valid_episodes"]) == list(range(N))
    assert meta["split"]["valid_episodes"] == [9]  # seed 509: 509 % 10 == 9
    assert meta["expert"]["success_rate"] == 1.0
    assert len(meta["digest"]["episodes"]) == N


def test_same_digest_with_one_and_two_workers(baseline, tmp_path):
    generate(SPEC, N, tmp_path / "w1", workers=1, commit_every=100, progress=False)
    assert _meta(tmp_path / "w1")["digest"]["value"] == _meta(baseline)["digest"]["value"]


def test_bad_input_is_refused_before_anything_is_written(tmp_path, baseline):
    with pytest.raises(ValueError, match="unknown task"):
        generate(GenerationSpec(task="tower"), 5, tmp_path / "a", progress=False)
    with pytest.raises(PixeldsError, match="positive"):
        generate(SPEC, 0, tmp_path / "b", progress=False)
    with pytest.raises(ValueError, match="evaluation range"):
        generate(
            GenerationSpec(task="block_stacking", seed_start=EVAL_SEED_START - 5),
            5,
            tmp_path / "c",
            progress=False,
        )
    other = GenerationSpec(task="house_building_1", seed_start=500)
    with pytest.raises(PixeldsError, match="holds a different dataset"):
        generate(other, 5, baseline, resume=True, progress=False)
    with pytest.raises(PixeldsError, match="pass --resume"):
        generate(SPEC, N, baseline, progress=False)
    junk = tmp_path / "junk"
    junk.mkdir()
    (junk / "notes.txt").write_text("mine")
    with pytest.raises(PixeldsError, match="not empty"):
        generate(SPEC, 5, junk, progress=False)
    assert (junk / "notes.txt").read_text() == "mine"
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists() and not (tmp_path / "c").exists()


def test_second_writer_is_refused(tmp_path):
    paths = DatasetPaths(tmp_path / "locked")
    with writer_lock(paths), pytest.raises(PixeldsError, match="another pixelds process"):
        generate(SPEC, 3, paths.root, progress=False)


def test_disk_full_mid_run_keeps_committed_shards_and_resumes(tmp_path, baseline, monkeypatch):
    from pixelds.data import shards

    real_add = shards.ShardWriter.add
    calls = {"n": 0}

    def failing_add(self, record, keep):
        calls["n"] += 1
        if calls["n"] == 7:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_add(self, record, keep)

    monkeypatch.setattr(shards.ShardWriter, "add", failing_add)
    root = tmp_path / "full"
    with pytest.raises(OSError, match="No space left"):
        generate(SPEC, N, root, workers=1, commit_every=4, progress=False)
    assert len(list((root / ".pixelds/shards").iterdir())) == 1  # the 4 committed episodes survived
    monkeypatch.setattr(shards.ShardWriter, "add", real_add)
    generate(SPEC, N, root, workers=1, commit_every=4, resume=True, progress=False)
    assert _meta(root)["digest"]["value"] == _meta(baseline)["digest"]["value"]


def _cli(root: Path, *extra: str, fault: str | None = None) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    if fault:
        env["PIXELDS_FAULT"] = fault
    cmd = [
        sys.executable,
        "-m",
        "pixelds.cli.main",
        "generate",
        "--task",
        "block_stacking",
        "--config",
        "num_cubes=3",
        "--seed-start",
        "500",
        "--episodes",
        str(N),
        "--out",
        str(root),
        "--workers",
        "2",
        "--commit-every",
        "4",
        "--quiet",
        *extra,
    ]
    return subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)


# Two kill points in the default suite (mid-write, mid-swap); the other three with -m slow (CI runs both).
@pytest.mark.parametrize(
    "fault",
    [
        pytest.param("rollout:6", id="mid-episode", marks=pytest.mark.slow),
        pytest.param("save_episode:3", id="mid-write"),
        pytest.param("finalize:2", id="before-finalize", marks=pytest.mark.slow),
        pytest.param("merge:1", id="before-swap", marks=pytest.mark.slow),
        pytest.param("swap:1", id="mid-swap"),
    ],
)
def test_sigkill_then_resume_gives_the_same_dataset(tmp_path, baseline, fault):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root = tmp_path / "killed"
    killed = _cli(root, fault=fault)
    assert killed.returncode == -signal.SIGKILL, killed.stderr[-2000:]
    resumed = _cli(root, "--resume")
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    meta = _meta(root)
    assert meta["seeds"]["kept"] == list(range(500, 500 + N))
    assert meta["digest"]["value"] == _meta(baseline)["digest"]["value"]
    ds = LeRobotDataset("local/block_stacking", root=root)
    assert ds.num_episodes == N and len({int(ds[i]["episode_seed"]) for i in range(len(ds))}) == N
    assert not (root / ".pixelds/shards").exists() or not any((root / ".pixelds/shards").iterdir())


@pytest.mark.parametrize(
    ("fault", "says"),
    [("worker_start:1:raise", "could not start: InjectedFault"), ("worker_start:1", "died 4 times")],
    ids=["start-up-error", "killed-at-start"],
)
def test_workers_that_cannot_start_end_the_command_in_one_line_and_leave_the_dataset(
    tmp_path, baseline, fault, says
):
    import shutil

    root = tmp_path / "extended"
    shutil.copytree(baseline, root)
    before = _meta(root)
    r = _cli(root, "--resume", "--episodes", str(N + 4), fault=fault)  # a hang fails on the timeout
    assert r.returncode == 1, r.stderr[-2000:]
    assert r.stderr.strip().count("\n") == 0 and says in r.stderr, r.stderr[-2000:]
    assert _meta(root) == before
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    assert LeRobotDataset("local/block_stacking", root=root).num_episodes == N


def test_cli_reports_bad_input_in_one_line(tmp_path):
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "pixelds.cli.main",
            "generate",
            "--task",
            "tower",
            "--out",
            str(tmp_path / "x"),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 1
    assert r.stderr.strip().count("\n") == 0 and "unknown task 'tower'" in r.stderr
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "pixelds.cli.main",
            "generate",
            "--out",
            "/etc/hostname/ds",
            "--episodes",
            "2",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 1 and r.stderr.strip().count("\n") == 0, r.stderr
