"""The two storage schemas: datasets now store the pictures as LeRobot depth-map images (schema 2), and
a dataset written before, with 2-D arrays (schema 1; ``tests/data/dataset_schema1``, written by pixelds
at commit 08a4df0), still reads into the very same frames everywhere pixelds reads one."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

from pixelds.data.cards.card import card_values
from pixelds.data.features import episode_digest
from pixelds.data.generate import generate
from pixelds.data.hdf5_export import export_hdf5
from pixelds.data.reading import read_episode
from pixelds.data.spec import GenerationSpec
from pixelds.data.validation import validate
from pixelds.errors import PixeldsError
from pixelds.learning.prefill import load_dataset_episodes
from pixelds.viz.view import episode_page

OLD = Path(__file__).parent / "data" / "dataset_schema1"
SPEC = GenerationSpec(task="block_stacking", env={"num_cubes": 2}, seed_start=7)  # what OLD holds


def _json(path: Path) -> dict:
    return json.loads(path.read_text())


@pytest.fixture(scope="module")
def new(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("schema2") / "ds"
    generate(SPEC, 3, root, workers=1, progress=False)
    return root


def test_the_fixture_is_schema_1_and_still_passes_validation():
    assert _json(OLD / "meta/pixelds.json")["format"] == "pixelds-dataset/1"
    assert "observation.depth" in _json(OLD / "meta/info.json")["features"]
    report = validate(OLD)
    assert report.ok, [c.message for c in report.checks if c.status != "PASS"]
    assert "2-D arrays (schema 1)" in report.check("schema").message


def test_new_datasets_store_depth_map_images(new):
    feats = _json(new / "meta/info.json")["features"]
    assert "observation.depth" not in feats and "observation.in_hand" not in feats
    for key, side in (("observation.images.depth", 90), ("observation.images.in_hand", 24)):
        assert feats[key]["dtype"] == "image" and feats[key]["shape"] == [side, side, 1]
        assert feats[key]["info"] == {"is_depth_map": True, "depth_unit": "m"}
    report = validate(new)
    assert report.ok and "depth-map images" in report.check("schema").message


def test_same_seeds_give_the_same_recorded_digests_in_both_schemas(new):
    """The digests recorded at generation are over the in-memory frames, so they name the content, not
    its storage (that the stored frames read back to them is checked by the next test and validate)."""
    old_meta, new_meta = _json(OLD / "meta/pixelds.json"), _json(new / "meta/pixelds.json")
    assert old_meta["seeds"]["kept"] == new_meta["seeds"]["kept"]
    assert old_meta["digest"] == new_meta["digest"]


def test_every_reader_gives_the_same_frames_from_either_schema(new, tmp_path):
    info_old, info_new = _json(OLD / "meta/info.json"), _json(new / "meta/info.json")
    for ep in range(3):
        a, b = read_episode(OLD, info_old, ep), read_episode(new, info_new, ep)
        assert a.keys() == b.keys() and episode_digest(a) == episode_digest(b)
        assert a["observation.depth"].shape[1:] == (90, 90) and a["observation.depth"].max() > 0.01
    # the replay-buffer fill
    old_eps, new_eps = load_dataset_episodes(OLD), load_dataset_episodes(new)
    for field in ("depth", "in_hand", "action", "tau", "is_last"):
        assert np.array_equal(getattr(old_eps, field), getattr(new_eps, field)), field
    # the card and the episode viewer
    old_card, new_card = card_values(OLD), card_values(new)
    assert "2-D float32 arrays (schema 1)" in old_card["pictures_note"] and old_card["depth_unit_arg"] == ""
    assert (old_card["depth_key"], old_card["depth_item_shape"]) == ("observation.depth", "90, 90")
    assert (new_card["depth_key"], new_card["depth_item_shape"]) == ("observation.images.depth", "1, 90, 90")
    assert episode_page(OLD, 1).count("<img") == episode_page(new, 1).count("<img") > 0
    # the HDF5 export
    export_hdf5(OLD, tmp_path / "old.hdf5")
    export_hdf5(new, tmp_path / "new.hdf5")
    with h5py.File(tmp_path / "old.hdf5") as f, h5py.File(tmp_path / "new.hdf5") as g:
        for ep in f["data"]:
            for key in ("obs/depth", "obs/in_hand", "next_obs/depth", "actions"):
                assert np.array_equal(f[f"data/{ep}/{key}"][()], g[f"data/{ep}/{key}"][()])


def test_depth_map_statistics_are_over_pixels_in_metres(new):
    stats = _json(new / "meta/stats.json")["observation.images.depth"]
    depth = load_dataset_episodes(new).depth
    assert np.asarray(stats["min"]).shape == (1, 1, 1)  # one channel, as lerobot's image statistics
    assert np.isclose(np.asarray(stats["max"]).item(), depth.max(), atol=1e-6)
    assert np.isclose(np.asarray(stats["mean"]).item(), depth.mean(), atol=1e-6)


def test_resuming_a_schema_1_dataset_is_refused_in_one_line(tmp_path):
    copy = tmp_path / "old"
    shutil.copytree(OLD, copy)
    with pytest.raises(
        PixeldsError, match="older storage pixelds-dataset/1.*generate into a new folder"
    ) as exc:
        generate(SPEC, 5, copy, workers=1, resume=True, progress=False)
    assert "\n" not in str(exc.value)
    assert validate(copy).ok  # nothing was changed


def test_validation_catches_a_lerobot_that_rescales_the_heights(new, monkeypatch):
    """lerobot 0.6+ returns depth maps in millimetres unless asked for metres: the loadability check
    compares what LeRobotDataset returns with the stored heights, so a unit change is caught."""
    from pixelds.data import lerobot_compat

    real = lerobot_compat.open_lerobot_dataset

    class InMillimetres:
        def __init__(self, ds):
            self.ds, self.num_episodes = ds, ds.num_episodes

        def __len__(self):
            return len(self.ds)

        def __getitem__(self, i):
            item = dict(self.ds[i])
            item["observation.images.depth"] = item["observation.images.depth"] * 1000
            return item

    monkeypatch.setattr(lerobot_compat, "open_lerobot_dataset", lambda *a, **k: InMillimetres(real(*a, **k)))
    check = validate(new).check("loadability")
    assert check.status == "FAIL" and "differs from the stored heights" in check.message
