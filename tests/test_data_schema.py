"""One storage format: datasets store the pictures as LeRobot depth-map images (``pixelds-dataset/2``),
and a dataset of the schema before it (``pixelds-dataset/1``: 2-D float32 arrays, read by git tag
v0.1.0) is refused in one line wherever pixelds opens it."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from pixelds.cli.main import main
from pixelds.data.cards.card import card_values, write_card
from pixelds.data.features import DEPTH_MAPS
from pixelds.data.generate import generate
from pixelds.data.hdf5_export import export_hdf5
from pixelds.data.hub import push_dataset
from pixelds.data.reading import decode_depth_maps, load_dataset_episodes
from pixelds.data.spec import GenerationSpec, format_error
from pixelds.data.validation import format_report, validate
from pixelds.errors import PixeldsError
from pixelds.viz.view import episode_page

SPEC = GenerationSpec(task="block_stacking", env={"num_cubes": 2}, seed_start=7)
# The combined digest pixelds 0.1.0 recorded for SPEC's 3 episodes stored in schema 1: the digest is
# over the in-memory frames, so regenerating a schema-1 dataset gives back its digests.
SCHEMA_1_DIGEST = "b70c7a9a47342f6c783419888268302791c63ca0c26a1db8e9ad9bc87f535d1f"
OLD_FORMAT = "pixelds-dataset/1"


def _json(path: Path) -> dict:
    return json.loads(path.read_text())


def _write_json(path: Path, obj: dict) -> None:
    path.write_text(json.dumps(obj, indent=2))


def refusal(root: Path) -> str:
    return (
        f"{root}: dataset format pixelds-dataset/1 (schema 1, written by pixelds 0.1.0 or earlier); this "
        "pixelds reads pixelds-dataset/2: regenerate it with pixelds generate (the same seeds give the "
        "same content digests) or read it after git checkout v0.1.0 (commit f4cf866)"
    )


@pytest.fixture(scope="module")
def new(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("schema2") / "ds"
    generate(SPEC, 3, root, workers=1, progress=False)
    return root


@pytest.fixture(scope="module")
def old(new, tmp_path_factory) -> Path:
    """``new`` as pixelds 0.1.0 stored it: format 1 in pixelds.json, and the pictures as 2-D float32
    arrays under their in-memory names in info.json and the data files."""
    root = tmp_path_factory.mktemp("schema1") / "ds"
    shutil.copytree(new, root)
    meta = _json(root / "meta/pixelds.json")
    meta["format"] = meta["generation"]["format"] = OLD_FORMAT
    _write_json(root / "meta/pixelds.json", meta)
    info = _json(root / "meta/info.json")
    for held, stored in DEPTH_MAPS.items():
        side = info["features"].pop(stored)["shape"][0]
        info["features"][held] = {"dtype": "float32", "shape": [side, side], "names": ["row", "col"]}
    _write_json(root / "meta/info.json", info)
    for path in sorted((root / "data").glob("chunk-*/file-*.parquet")):
        table = pq.read_table(path)
        for held, stored in DEPTH_MAPS.items():
            side = info["features"][held]["shape"][0]
            arrays = decode_depth_maps(table.column(stored), (side, side))
            column = pa.array([a.tolist() for a in arrays], pa.list_(pa.list_(pa.float32())))
            i = table.schema.get_field_index(stored)
            table = table.set_column(i, held, column)
        pq.write_table(table, path)
    return root


def test_new_datasets_store_depth_map_images(new):
    feats = _json(new / "meta/info.json")["features"]
    assert "observation.depth" not in feats and "observation.in_hand" not in feats
    for key, side in (("observation.images.depth", 90), ("observation.images.in_hand", 24)):
        assert feats[key]["dtype"] == "image" and feats[key]["shape"] == [side, side, 1]
        assert feats[key]["info"] == {"is_depth_map": True, "depth_unit": "m"}
    report = validate(new)
    assert report.ok and "depth-map images" in report.check("schema").message


def test_the_same_seeds_give_the_digests_schema_1_recorded(new):
    meta = _json(new / "meta/pixelds.json")
    assert meta["format"] == "pixelds-dataset/2" and meta["seeds"]["kept"] == [7, 8, 9]
    assert meta["digest"]["value"] == SCHEMA_1_DIGEST


def test_validate_reports_a_schema_1_dataset_as_a_failed_check(old, capsys):
    report = validate(old)
    structure = report.check("structure")
    assert structure.status == "FAIL" and structure.message == refusal(old)
    assert all(c.status == "SKIP" for c in report.checks if c.name != "structure")
    assert refusal(old) in format_report(report).splitlines()[1]
    assert main(["validate", str(old)]) == 1
    out = capsys.readouterr().out
    assert f"FAIL  structure    {refusal(old)}" in out.splitlines() and "INVALID: 1 failed" in out


def test_every_other_reader_refuses_a_schema_1_dataset_in_one_line(old, tmp_path, capsys):
    before = {p: p.read_bytes() for p in old.rglob("*") if p.is_file() and ".pixelds" not in p.parts}
    readers = {
        "card": lambda: card_values(old),
        "write card": lambda: write_card(old, tmp_path / "README.md"),
        "export-hdf5": lambda: export_hdf5(old, tmp_path / "old.hdf5"),
        "push": lambda: push_dataset(old, "someone/old", dry_run=True),
        "view": lambda: episode_page(old, 0),
        "generate --resume": lambda: generate(SPEC, 5, old, workers=1, resume=True, progress=False),
    }
    for name, read in readers.items():
        with pytest.raises(PixeldsError) as exc:
            read()
        assert str(exc.value) == refusal(old), name
    assert main(["export-hdf5", str(old), str(tmp_path / "cli.hdf5")]) == 1
    assert capsys.readouterr().err == f"pixelds export-hdf5: error: {refusal(old)}\n"
    assert not (tmp_path / "README.md").exists() and not list(tmp_path.glob("*.hdf5"))
    with pytest.raises(PixeldsError) as exc:  # and the pre-fill of a run
        load_dataset_episodes(old)
    assert str(exc.value) == refusal(old)
    after = {p: p.read_bytes() for p in old.rglob("*") if p.is_file() and ".pixelds" not in p.parts}
    assert after == before  # nothing was changed


@pytest.mark.parametrize("fmt", ["pixelds-dataset/3", None])
def test_an_unknown_format_is_refused_too(fmt):
    meta = {} if fmt is None else {"format": fmt}
    assert format_error(meta, "DIR") == (
        f"DIR: dataset format {fmt!r} is not one pixelds writes; this pixelds reads pixelds-dataset/2"
    )
    assert format_error({"format": "pixelds-dataset/2"}, "DIR") is None


def test_depth_map_statistics_are_over_pixels_in_metres(new):
    stats = _json(new / "meta/stats.json")["observation.images.depth"]
    depth = load_dataset_episodes(new).depth
    assert np.asarray(stats["min"]).shape == (1, 1, 1)  # one channel, as lerobot's image statistics
    assert np.isclose(np.asarray(stats["max"]).item(), depth.max(), atol=1e-6)
    assert np.isclose(np.asarray(stats["mean"]).item(), depth.mean(), atol=1e-6)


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
