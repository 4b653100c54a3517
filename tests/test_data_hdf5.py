"""pixelds export-hdf5: a robomimic-layout file that robomimic's loader reads, holding exactly the
dataset's frames, and never left half-written under its final name."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

from pixelds.cli.main import main
from pixelds.data import hdf5_export
from pixelds.data.features import HEIGHT_QUANTUM, feature_table, quantize_heights, stored_name
from pixelds.data.generate import generate
from pixelds.data.hdf5_export import export_hdf5
from pixelds.data.spec import GenerationSpec
from pixelds.env.seeds import split_of
from pixelds.errors import PixeldsError

SPEC = GenerationSpec(task="block_stacking", env={"num_cubes": 3}, seed_start=2013)
N = 9
OBS = {"depth": "observation.depth", "in_hand": "observation.in_hand", "holding": "observation.state"}


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("hdf5") / "ds"
    generate(SPEC, N, root, workers=1, progress=False)
    return root


@pytest.fixture(scope="module")
def exported(dataset, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("out") / "demos.hdf5"
    res = export_hdf5(dataset, out)
    assert res.out == out and res.demos == N
    return out


@pytest.fixture(scope="module")
def frames(dataset) -> dict[int, dict[str, np.ndarray]]:
    """Episode -> feature -> (T + 1, ...) arrays, read through stock lerobot."""
    from pixelds.data.lerobot_compat import open_lerobot_dataset

    ds = open_lerobot_dataset("local/block_stacking", dataset)  # depth maps in metres on every lerobot
    out: dict[int, dict[str, list]] = {}
    for i in range(len(ds)):
        item = ds[i]
        ep = out.setdefault(int(item["episode_index"]), {})
        for k, v in item.items():
            if hasattr(v, "numpy"):
                ep.setdefault(k, []).append(v.numpy())
    shapes = {k: s for k, (_, s, _, _) in feature_table(90, 24).items()}  # lerobot gives (1,) as ()
    # lerobot's names: the pictures are depth-map images, (1, H, W) each
    return {
        e: {k: np.stack(d[stored_name(k)]).reshape(-1, *s) for k, s in shapes.items() if stored_name(k) in d}
        for e, d in out.items()
    }


def _meta(root: Path) -> dict:
    return json.loads((root / "meta/pixelds.json").read_text())


def test_robomimic_style_read(exported, dataset):
    meta = _meta(dataset)
    with h5py.File(exported, "r") as f:
        data = f["data"]
        env_args = json.loads(data.attrs["env_args"])
        assert env_args["env_name"] == "block_stacking" and env_args["type"] == "pixelds"
        assert env_args["env_kwargs"] == meta["env_config"]
        assert env_args["pixelds"]["seeds"]["kept"] == meta["seeds"]["kept"]
        assert env_args["pixelds"]["seed_ranges"] == meta["seed_ranges"]
        assert env_args["pixelds"]["digest"] == meta["digest"]["value"]
        # robomimic: demos = sorted(data.keys(), key=lambda x: int(x[5:]))
        demos = sorted(data.keys(), key=lambda x: int(x[5:]))
        assert demos == [f"demo_{i}" for i in range(N)]
        assert sum(int(data[d].attrs["num_samples"]) for d in demos) == int(data.attrs["total"])
        assert int(data.attrs["total"]) == meta["counts"]["frames"] - N
        for d in demos:
            g = data[d]
            t = int(g.attrs["num_samples"])
            assert set(g["obs"].keys()) == set(g["next_obs"].keys()) == set(OBS)
            assert g["obs/depth"].shape == (t, 90, 90) and g["obs/depth"].dtype == np.float32
            assert g["obs/in_hand"].shape == (t, 24, 24) and g["obs/holding"].shape == (t, 1)
            assert g["actions"].shape == (t, 3) and g["actions"].dtype == np.float32
            assert g["actions_int"].dtype == np.int64 and g["rewards"].shape == g["dones"].shape == (t,)
            assert g["obs/depth"].compression == "gzip" and g["obs/depth"].compression_opts == 4
        masks = {k: [e.decode("utf-8") for e in np.array(f[f"mask/{k}"][:])] for k in ("train", "valid")}
        assert f["mask/train"].dtype.kind == "S"
        assert sorted(masks["train"] + masks["valid"], key=lambda x: int(x[5:])) == demos
        assert not set(masks["train"]) & set(masks["valid"])
        for split, names in masks.items():
            for name in names:
                assert split_of(int(data[name].attrs["seed"])) == split
        assert masks["valid"], "the fixture should hold a validation episode (seed 2019)"


def test_arrays_equal_the_dataset_frames(exported, frames, dataset):
    meta = _meta(dataset)
    with h5py.File(exported, "r") as f:
        for ep, fr in frames.items():
            g = f[f"data/demo_{ep}"]
            t = int(g.attrs["num_samples"])
            assert t == len(fr["tau_star"]) - 1
            for key, feature in OBS.items():
                obs, nxt = g[f"obs/{key}"][()], g[f"next_obs/{key}"][()]
                assert np.array_equal(obs, fr[feature][:t]) and np.array_equal(nxt, fr[feature][1:])
                assert np.array_equal(nxt[:-1], obs[1:])  # next_obs[t] == obs[t + 1]
            depth = g["obs/depth"][()]
            assert depth.max() > 0.01  # cubes on the table, not an empty picture
            assert np.array_equal(quantize_heights(depth), depth)  # on the stored 0.1 mm grid
            assert np.abs(depth - fr["observation.depth"][:t]).max(initial=0) <= 0.5 * HEIGHT_QUANTUM
            assert np.array_equal(g["actions_int"][()], fr["action"][:t])
            assert np.array_equal(g["actions"][()], fr["action"][:t].astype(np.float32))
            assert np.array_equal(g["action_expert"][()], fr["action_expert"][:t])
            assert np.array_equal(g["rewards"][()], fr["next.reward"][:t, 0])
            assert g["dones"][()].tolist() == [0] * (t - 1) + [1]
            assert np.array_equal(g["tau_star"][()], fr["tau_star"][:t, 0])
            assert np.array_equal(g["next_tau_star"][()], fr["tau_star"][1:, 0])
            assert g["next_tau_star"][-1] == 0 and bool(g.attrs["success"])
            assert int(g.attrs["seed"]) == meta["seeds"]["kept"][ep] == int(fr["episode_seed"][0, 0])


def test_existing_file_is_kept_unless_force(dataset, exported, tmp_path):
    out = tmp_path / "x.hdf5"
    out.write_bytes(b"mine")
    with pytest.raises(PixeldsError, match="already exists"):
        export_hdf5(dataset, out)
    assert out.read_bytes() == b"mine"
    export_hdf5(dataset, out, force=True)
    with h5py.File(out, "r") as f:
        assert int(f["data"].attrs["total"]) == int(h5py.File(exported, "r")["data"].attrs["total"])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.hdf5"]


def test_crash_mid_write_leaves_no_file(dataset, tmp_path, monkeypatch):
    calls = []
    original = hdf5_export._write_demo

    def failing(*args, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            raise RuntimeError("simulated crash")
        return original(*args, **kwargs)

    monkeypatch.setattr(hdf5_export, "_write_demo", failing)
    with pytest.raises(RuntimeError, match="simulated crash"):
        export_hdf5(dataset, tmp_path / "a.hdf5")
    assert list(tmp_path.iterdir()) == []
    (tmp_path / "b.hdf5").write_bytes(b"old")
    calls.clear()
    with pytest.raises(RuntimeError, match="simulated crash"):
        export_hdf5(dataset, tmp_path / "b.hdf5", force=True)
    assert [p.name for p in tmp_path.iterdir()] == ["b.hdf5"] and (tmp_path / "b.hdf5").read_bytes() == b"old"


def test_errors_are_one_clear_line(tmp_path, dataset, capsys):
    with pytest.raises(PixeldsError, match="does not exist"):
        export_hdf5(tmp_path / "missing", tmp_path / "o.hdf5")
    (tmp_path / "empty").mkdir()
    with pytest.raises(PixeldsError, match="not a LeRobot dataset"):
        export_hdf5(tmp_path / "empty", tmp_path / "o.hdf5")
    assert main(["export-hdf5", str(tmp_path / "missing"), str(tmp_path / "o.hdf5")]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("pixelds export-hdf5: error:") and "\n" not in err
    assert not (tmp_path / "o.hdf5").exists()


def test_damaged_dataset_is_refused(dataset, tmp_path):
    bad = tmp_path / "ds"
    shutil.copytree(dataset, bad)
    meta = _meta(bad)
    meta["digest"]["episodes"][1] = "00" * 32
    (bad / "meta/pixelds.json").write_text(json.dumps(meta))
    with pytest.raises(PixeldsError, match="episode 1 .* does not match its digest"):
        export_hdf5(bad, tmp_path / "o.hdf5")
    (bad / ".pixelds").mkdir(exist_ok=True)
    (bad / ".pixelds/swap.json").write_text("{}")
    with pytest.raises(PixeldsError, match="interrupted merge"):
        export_hdf5(bad, tmp_path / "o.hdf5")
    assert not (tmp_path / "o.hdf5").exists()


def test_cli_export(dataset, tmp_path, capsys):
    out = tmp_path / "cli.hdf5"
    assert main(["export-hdf5", str(dataset), str(out)]) == 0
    assert f"{N} demos" in capsys.readouterr().out and out.is_file()
    assert main(["export-hdf5", str(dataset), str(out)]) == 1
    assert "--force" in capsys.readouterr().err
    assert main(["export-hdf5", str(dataset), str(out), "--force"]) == 0
