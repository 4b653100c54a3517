"""pixelds validate: passes on a fresh dataset, and names the right failing check for every kind of damage
(without a traceback), so a broken dataset is caught before anyone trains on it."""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from pixelds.cli.main import main
from pixelds.data import merge as merge_module
from pixelds.data.features import episode_digest
from pixelds.data.generate import generate
from pixelds.data.spec import GenerationSpec
from pixelds.data.validation import CHECKS, iter_episode_frames, schema_shapes, validate
from pixelds.env.seeds import EVAL_SEED_START

SPEC = GenerationSpec(task="block_stacking", env={"num_cubes": 3}, seed_start=1005)
N = 10
FRAMES_PER_FILE = 16  # several data files, so that a deleted file leaves the others to check


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("validate") / "ds"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(merge_module, "FRAMES_PER_FILE", FRAMES_PER_FILE)
        generate(SPEC, N, root, workers=1, progress=False)
    assert len(sorted((root / "data").glob("chunk-*/file-*.parquet"))) >= 3
    return root


@pytest.fixture
def copy(dataset, tmp_path) -> Path:
    dst = tmp_path / "ds"
    shutil.copytree(dataset, dst)
    return dst


def _meta_path(root: Path) -> Path:
    return root / "meta/pixelds.json"


def _edit_json(path: Path, fn: Callable[[dict], None]) -> None:
    obj = json.loads(path.read_text())
    fn(obj)
    path.write_text(json.dumps(obj))


def _data_files(root: Path) -> list[Path]:
    return sorted((root / "data").glob("chunk-*/file-*.parquet"))


def _rewrite_column(path: Path, name: str, fn: Callable[[np.ndarray, np.ndarray], np.ndarray]) -> None:
    """Rewrite one scalar/vector column of a data file in place, keeping the file's schema."""
    table = pq.read_table(path)
    i = table.schema.get_field_index(name)
    field = table.schema.field(i)
    col = table.column(name).combine_chunks()
    if pa.types.is_fixed_size_list(col.type):
        values = col.flatten().to_numpy().reshape(len(col), -1)
        new = fn(values.copy(), table.column("episode_index").to_numpy())
        arr = pa.FixedSizeListArray.from_arrays(
            pa.array(new.reshape(-1), type=col.type.value_type), new.shape[1]
        )
    else:
        new = fn(col.to_numpy(zero_copy_only=False).copy(), table.column("episode_index").to_numpy())
        arr = pa.array(new, type=col.type)
    pq.write_table(table.set_column(i, field, arr), path)


def _status(report) -> dict[str, str]:
    return {c.name: c.status for c in report.checks}


# ----------------------------------------------------------------------------- a sound dataset
def test_fresh_dataset_passes_every_check(dataset):
    report = validate(dataset)
    assert [c.name for c in report.checks] == list(CHECKS)
    assert report.ok, "\n".join(f"{c.name}: {c.message}" for c in report.checks)
    meta = json.loads(_meta_path(dataset).read_text())
    assert (report.episodes, report.frames) == (N, meta["counts"]["frames"])
    valid = sum(s % 10 == 9 for s in meta["seeds"]["kept"])
    assert valid >= 1 and report.check("split").message.startswith(f"{N - valid} train / {valid} valid")


def test_cli_exit_code_and_report(dataset, copy, capsys):
    assert main(["validate", str(dataset)]) == 0
    out = capsys.readouterr().out
    assert out.count("PASS") == len(CHECKS) and "OK: all 8 checks passed" in out
    # The load skipped on request leaves the verdict to the other checks.
    assert main(["validate", str(dataset), "--no-load"]) == 0
    assert "OK: 7 of 8 checks passed, 1 skipped (loadability)" in capsys.readouterr().out
    (copy / "meta/info.json").unlink()
    assert main(["validate", str(copy), "--no-load"]) == 1
    out = capsys.readouterr().out
    assert "FAIL  structure" in out and "info.json is missing" in out and "INVALID" in out
    assert main(["validate", str(copy), "--json"]) == 1
    as_json = json.loads(capsys.readouterr().out)
    assert as_json["ok"] is False and as_json["checks"][0]["status"] == "FAIL"


def test_missing_folder_is_a_failing_report(tmp_path):
    report = validate(tmp_path / "nothing")
    assert not report.ok and report.check("structure").status == "FAIL"
    assert all(c.skipped for c in report.checks[1:])


def test_streaming_reader_reassembles_episodes_across_batches_and_files(dataset):
    meta = json.loads(_meta_path(dataset).read_text())
    shapes = schema_shapes(90, 24)
    for batch_rows in (3, 1024):  # 3 rows: every episode spans record batches
        got = {
            ep: episode_digest(fr) for ep, fr in iter_episode_frames(_data_files(dataset), shapes, batch_rows)
        }
        assert [got[i] for i in range(N)] == meta["digest"]["episodes"]


# ----------------------------------------------------------------------------- damage
def _truncate_parquet(root: Path) -> None:
    path = _data_files(root)[0]
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _tamper_tau(root: Path) -> None:
    # Two episodes of the first file stop counting down correctly: both must be counted.
    def fn(tau, ep):
        for e in np.unique(ep)[:2]:
            tau[np.flatnonzero(ep == e)[0]] += 3
        return tau

    _rewrite_column(_data_files(root)[0], "tau_star", fn)


def _tamper_last_action(root: Path) -> None:
    def fn(action, ep):
        last = np.flatnonzero(np.r_[ep[1:] != ep[:-1], True])[0]
        action[last] = [0, 0, 0]
        return action

    _rewrite_column(_data_files(root)[0], "action", fn)


def _rename_feature(root: Path) -> None:
    def fn(info):
        info["features"]["observation.images.state"] = info["features"].pop("observation.state")

    _edit_json(root / "meta/info.json", fn)


def _drop_depth_marker(root: Path) -> None:
    _edit_json(root / "meta/info.json", lambda i: i["features"]["observation.images.depth"].pop("info"))


def _tamper_heightmap(root: Path) -> None:
    """One pixel of one stored heightmap raised by 1 cm, the TIFF rewritten as a valid image."""
    import io

    import PIL.Image

    path = _data_files(root)[0]
    table = pq.read_table(path)
    name = "observation.images.depth"
    rows = table.column(name).to_pylist()
    h = np.array(PIL.Image.open(io.BytesIO(rows[1]["bytes"])))
    h[10, 10] += 0.01
    buf = io.BytesIO()
    PIL.Image.fromarray(h).save(buf, format="TIFF")
    rows[1] = {**rows[1], "bytes": buf.getvalue()}
    i = table.schema.get_field_index(name)
    pq.write_table(
        table.set_column(i, table.schema.field(i), pa.array(rows, type=table.schema.field(i).type)), path
    )


def _seed_edit(root: Path) -> None:
    _edit_json(_meta_path(root), lambda m: m["seeds"]["kept"].__setitem__(3, m["seeds"]["kept"][3] + 10))


def _eval_seed(root: Path) -> None:
    def fn(m):
        m["seeds"]["kept"][0] = EVAL_SEED_START + 5  # same split (seed % 10) as before

    _edit_json(_meta_path(root), fn)


def _move_to_valid(root: Path) -> None:
    def fn(m):
        m["split"]["valid_episodes"].append(m["split"]["train_episodes"].pop(0))

    _edit_json(_meta_path(root), fn)


def _bump_frames(root: Path) -> None:
    _edit_json(_meta_path(root), lambda m: m["counts"].__setitem__("frames", m["counts"]["frames"] + 1))


def _bump_info_frames(root: Path) -> None:
    _edit_json(root / "meta/info.json", lambda i: i.__setitem__("total_frames", i["total_frames"] - 1))


def _edit_digest(root: Path) -> None:
    _edit_json(_meta_path(root), lambda m: m["digest"]["episodes"].__setitem__(2, "00" * 32))


def _old_version(root: Path) -> None:
    _edit_json(root / "meta/info.json", lambda i: i.__setitem__("codebase_version", "v2.1"))


DAMAGE: dict[str, tuple[Callable[[Path], None], set[str], str]] = {
    # name: (damage, checks that must FAIL, text in the first failing check's message)
    "info.json missing": (lambda r: (r / "meta/info.json").unlink(), {"structure"}, "info.json is missing"),
    "info.json invalid": (
        lambda r: (r / "meta/info.json").write_text("{nope"),
        {"structure"},
        "not valid JSON",
    ),
    "old codebase version": (_old_version, {"structure"}, "v2.1"),
    "pixelds.json missing": (lambda r: _meta_path(r).unlink(), {"structure"}, "pixelds.json is missing"),
    "pixelds.json invalid": (lambda r: _meta_path(r).write_text("[1,"), {"structure"}, "not valid JSON"),
    "pending merge": (
        lambda r: (r / ".pixelds/swap.json").write_text('{"merged": "x", "shards": []}'),
        {"structure"},
        "interrupted merge",
    ),
    "parquet cut in half": (_truncate_parquet, {"counts"}, "cannot read data/chunk-000/file-000.parquet"),
    "data file deleted": (lambda r: _data_files(r)[1].unlink(), {"counts", "digest"}, "is missing"),
    "feature renamed with image": (_rename_feature, {"schema"}, "contains 'image'"),
    "depth-map marker removed": (_drop_depth_marker, {"schema"}, "info.is_depth_map is None"),
    "heightmap pixel changed": (_tamper_heightmap, {"digest"}, "1 of 10 episode digests differ"),
    "pixelds.json frame count": (_bump_frames, {"counts"}, "frames counts disagree"),
    "info.json frame count": (_bump_info_frames, {"counts"}, "frames counts disagree"),
    "pixelds.json seed": (_seed_edit, {"frames"}, "differs from pixelds.json seeds.kept"),
    "evaluation seed": (_eval_seed, {"frames"}, "differs from pixelds.json seeds.kept"),
    "pixelds.json split": (_move_to_valid, {"split"}, "wrong split"),
    "pixelds.json digest": (_edit_digest, {"digest"}, "1 of 10 episode digests differ"),
    "tau_star tampered": (_tamper_tau, {"tau_star", "digest"}, "in 2 of"),
    "action on is_last": (_tamper_last_action, {"frames", "digest"}, "action is not -1s"),
}


@pytest.mark.parametrize("name", list(DAMAGE))
def test_damage_is_reported_by_the_right_check(copy, name):
    damage, must_fail, text = DAMAGE[name]
    damage(copy)
    report = validate(copy, load=False)  # no exception, whatever the damage
    status = _status(report)
    assert not report.ok
    failed = {c.name for c in report.failed}
    assert must_fail <= failed, status
    first = next(c for c in report.checks if c.name in must_fail and not c.ok)
    assert text in first.message, first.message
    # A damage that only touches pixelds metadata leaves the checks it does not concern passing.
    if name in ("pixelds.json digest", "pixelds.json split", "pending merge"):
        assert failed == must_fail, status


def test_checks_that_cannot_run_are_skipped_with_a_reason(copy):
    _truncate_parquet(copy)
    report = validate(copy)
    status = _status(report)
    assert status["structure"] == status["schema"] == "PASS" and status["counts"] == "FAIL"
    for name in ("loadability", "frames", "tau_star", "digest"):
        assert status[name] == "SKIP" and report.check(name).message.startswith("skipped:")
    assert status["split"] == "PASS"
    # Reporting only some checks does not hide the failure behind the ones skipped for it.
    only = validate(copy, only=["split", "digest"])
    assert _status(only) == {"split": "PASS", "digest": "SKIP"} and not only.ok
    assert not validate(copy, load=False).ok  # --no-load neutral only for the load itself


def test_evaluation_seed_is_named(copy):
    _eval_seed(copy)
    messages = " ".join(validate(copy, load=False).check("frames").details)
    assert "outside the dataset range" in messages


def test_unloadable_dataset_fails_loadability(copy):
    (copy / "meta/tasks.parquet").write_bytes(b"not a parquet file")
    report = validate(copy)
    assert report.check("loadability").status == "FAIL"
    assert "LeRobotDataset failed" in report.check("loadability").message
    assert report.check("digest").ok and report.check("counts").ok
