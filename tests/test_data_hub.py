"""pixelds push: what would reach the Hub, offline, with huggingface_hub's HfApi mocked.

The fake Hub resolves upload_folder's allow/ignore patterns against the real files with
huggingface_hub's own filter (plus its default ignore patterns, as upload_folder does), so the tests
check the set of paths that would really go up, not just the arguments. Any attempt to open a network
connection fails the test.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from fakehub import SECRET

from pixelds.cli.main import main
from pixelds.data import lerobot_compat as compat
from pixelds.data.cards.card import card_marker
from pixelds.data.generate import generate
from pixelds.data.hub import plan_upload, push_dataset
from pixelds.data.spec import GenerationSpec

SPEC = GenerationSpec(task="block_stacking", env={"num_cubes": 3}, seed_start=40)
N = 8
TARGET = "alice/stack3"
EXPECTED = {
    "README.md",
    "preview.png",
    "data/chunk-000/file-000.parquet",
    "meta/info.json",
    "meta/pixelds.json",
    "meta/stats.json",
    "meta/tasks.parquet",
    "meta/episodes/chunk-000/file-000.parquet",
}


@pytest.fixture(scope="module")
def source(tmp_path_factory) -> Path:
    # Generated with the default repo id ("local/block_stacking"): the push target differs.
    root = tmp_path_factory.mktemp("hub") / "ds"
    generate(SPEC, N, root, workers=1, progress=False, command="pixelds generate --episodes 8")
    return root


@pytest.fixture
def ds(source, tmp_path) -> Path:
    """A fresh copy per test, with the litter a real dataset folder collects in its work area."""
    root = tmp_path / "ds"
    shutil.copytree(source, root)
    merged = root / ".pixelds/tmp/merged/data/chunk-000"
    merged.mkdir(parents=True)
    shutil.copy(root / "data/chunk-000/file-000.parquet", merged)
    (root / ".pixelds/tmp/merged/README.md").write_text("not this one")
    (root / "meta/.pixelds.json.tmp-4242").write_text("{}")  # an interrupted atomic write
    (root / ".README.md.tmp-4242").write_text("half a card")
    return root


def _one_line_error(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert err and len(err.splitlines()) == 1, err
    return err


# ----------------------------------------------------------------------------- tests
def test_plan_upload_is_the_lerobot_files_and_the_card_only(ds):
    (ds / "README.md").write_text("x")
    (ds / "preview.png").write_bytes(b"x")
    assert set(plan_upload(ds)) == EXPECTED


def test_push_uploads_the_dataset_with_our_card_to_the_target_repo(ds, hub, token, capsys):
    assert not (ds / "README.md").exists()
    assert main(["push", str(ds), "--repo-id", TARGET]) == 0
    out = capsys.readouterr().out
    assert f"https://huggingface.co/datasets/{TARGET}" in out

    assert hub.names() == ["create_repo", "upload_folder", "upload_file", "delete_tag", "create_tag"]
    repo = hub.kwargs("create_repo")
    assert (repo["repo_id"], repo["repo_type"], repo["private"], repo["exist_ok"]) == (
        TARGET,
        "dataset",
        False,
        True,
    )
    folder = hub.kwargs("upload_folder")
    assert folder["repo_id"] == TARGET and folder["repo_type"] == "dataset" and folder["revision"] is None
    assert Path(folder["folder_path"]).resolve() == ds.resolve()

    # Exactly the dataset and the card go up; nothing from the work area or half-written files.
    assert set(hub.uploaded) == EXPECTED
    assert not any(p.startswith(".") or "/." in p for p in hub.uploaded)
    assert (
        hub.uploaded["data/chunk-000/file-000.parquet"]
        == (ds / "data/chunk-000/file-000.parquet").read_bytes()
    )

    # README.md is our card, rendered for the target repo id, both in the folder upload and in the
    # card commit lerobot makes afterwards (which would otherwise replace it with lerobot's card).
    card = (ds / "README.md").read_bytes()
    assert hub.uploaded["README.md"] == card
    assert hub.card_uploads == [card]
    assert hub.kwargs("upload_file")["path_in_repo"] == "README.md"
    text = card.decode()
    assert card_marker(text)["repo_id"] == TARGET
    assert f'LeRobotDataset("{TARGET}", depth_output_unit="m")' in text
    assert "[More Information Needed]" not in text and "This dataset was created using" not in text
    assert hub.uploaded["preview.png"][:8] == b"\x89PNG\r\n\x1a\n"
    assert hub.kwargs("create_tag")["tag"] == "v3.0"


def test_private_and_branch_reach_the_hub(ds, hub, token):
    assert main(["push", str(ds), "--repo-id", TARGET, "--private", "--branch", "dev"]) == 0
    assert hub.kwargs("create_repo")["private"] is True
    branch = hub.kwargs("create_branch")
    # From main (a new repo has no v3.0 tag to branch from), and the v3.0 tag is not moved to it.
    assert branch["branch"] == "dev" and branch["revision"] is None and branch["exist_ok"] is True
    assert hub.kwargs("upload_folder")["revision"] == "dev"
    assert hub.kwargs("upload_file")["revision"] == "dev"
    assert "create_tag" not in hub.names() and "delete_tag" not in hub.names()
    assert set(hub.uploaded) == EXPECTED


def test_large_folder_upload_uses_the_same_file_set(ds, hub, token, capsys):
    assert main(["push", str(ds), "--repo-id", TARGET, "--large-folder"]) == 0
    if compat.large_folder_upload():  # lerobot 0.4 / 0.6
        assert "upload_folder" not in hub.names()
        assert hub.kwargs("upload_large_folder")["repo_id"] == TARGET
    else:  # lerobot 0.7 ignores the flag and says upload_folder handles all sizes; pixelds says so too
        assert "upload_large_folder" not in hub.names()
        assert hub.kwargs("upload_folder")["repo_id"] == TARGET
        assert "--large-folder has no effect" in capsys.readouterr().out
    assert set(hub.uploaded) == EXPECTED


def test_missing_token_fails_in_one_line_before_anything(ds, hub, monkeypatch, tmp_path, capsys):
    import huggingface_hub.constants as constants

    monkeypatch.delenv("HF_TOKEN", raising=False)
    monkeypatch.delenv("HUGGING_FACE_HUB_TOKEN", raising=False)
    monkeypatch.setattr(constants, "HF_TOKEN_PATH", str(tmp_path / "no-token-file"))
    assert main(["push", str(ds), "--repo-id", TARGET]) == 1
    err = _one_line_error(capsys)
    assert "token" in err and "HF_TOKEN" in err
    assert hub.calls == []
    assert not (ds / "README.md").exists()  # failed before touching the dataset either


def test_token_is_never_printed_logged_passed_or_written(ds, hub, token, capfd, caplog):
    import logging

    caplog.set_level(logging.DEBUG)
    (ds / "README.md").write_text('# old\n<!-- pixelds-card: {"digest": "0"} -->\n')  # stale: re-rendered
    assert main(["push", str(ds), "--repo-id", TARGET, "--branch", "dev"]) == 0
    out, err = capfd.readouterr()
    assert SECRET not in out and SECRET not in err and SECRET not in caplog.text
    assert "rendered the card again" in out
    assert SECRET not in repr(hub.calls)  # the token is left to huggingface_hub, never passed around
    for f in ds.rglob("*"):
        if f.is_file():
            assert SECRET.encode() not in f.read_bytes(), f
    assert all(SECRET.encode() not in v for v in hub.uploaded.values())


@pytest.mark.parametrize(
    "breakage, message",
    [
        ("swap", "interrupted merge"),
        ("no_pixelds_json", "pixelds.json is missing"),
        ("no_info_json", "info.json is missing"),
        ("pending_shard", "un-merged shards"),
        ("wrong_counts", "inconsistent"),
        ("foreign_readme", "not a pixelds card"),
    ],
)
def test_broken_datasets_are_refused_in_one_line(ds, hub, token, capsys, breakage, message):
    if breakage == "swap":
        (ds / ".pixelds/swap.json").write_text(json.dumps({"merged": str(ds / ".pixelds/tmp/merged")}))
    elif breakage == "no_pixelds_json":
        (ds / "meta/pixelds.json").unlink()
    elif breakage == "no_info_json":  # lerobot would download the target repo into the folder
        (ds / "meta/info.json").unlink()
    elif breakage == "pending_shard":
        (ds / ".pixelds/shards/shard-000000040").mkdir(parents=True)
    elif breakage == "wrong_counts":
        meta = json.loads((ds / "meta/pixelds.json").read_text())
        meta["counts"]["frames"] += 1
        (ds / "meta/pixelds.json").write_text(json.dumps(meta))
    elif breakage == "foreign_readme":
        (ds / "README.md").write_text("# my hand-written notes\n")
    assert main(["push", str(ds), "--repo-id", TARGET]) == 1
    assert message in _one_line_error(capsys)
    assert hub.calls == []
    if breakage == "foreign_readme":
        assert (ds / "README.md").read_text() == "# my hand-written notes\n"


def test_push_waits_for_no_one_while_a_writer_holds_the_dataset(ds, hub, token, capsys):
    from pixelds.data.layout import DatasetPaths, writer_lock

    with writer_lock(DatasetPaths(ds)):  # as a running `pixelds generate` would
        assert main(["push", str(ds), "--repo-id", TARGET]) == 1
    assert "another pixelds process is writing" in _one_line_error(capsys)
    assert hub.calls == []


def test_card_for_another_repo_is_rendered_again(ds, hub, token, capsys):
    assert main(["card", str(ds), "--repo-id", "bob/other", "--license", "cc-by-4.0"]) == 0
    assert main(["push", str(ds), "--repo-id", TARGET]) == 0
    assert "rendered for repo id bob/other" in capsys.readouterr().out
    text = hub.uploaded["README.md"].decode()
    assert "bob/other" not in text and TARGET in text
    assert "license: cc-by-4.0" in text  # the card's own license is kept


def test_current_card_is_uploaded_as_is_hand_edits_included(ds, hub, token):
    assert main(["card", str(ds), "--repo-id", TARGET]) == 0
    readme = ds / "README.md"
    edited = readme.read_text().replace("pretty_name: '", "pretty_name:   '") + "\nMaintained by Alice.\n"
    readme.write_text(edited)
    preview_mtime = (ds / "preview.png").stat().st_mtime_ns
    assert main(["push", str(ds), "--repo-id", TARGET]) == 0
    assert hub.uploaded["README.md"] == hub.card_uploads[0] == edited.encode()
    assert (ds / "preview.png").stat().st_mtime_ns == preview_mtime


def test_hub_errors_are_one_line_and_stop_the_push(ds, hub, token, capsys):
    from huggingface_hub.errors import HfHubHTTPError

    if compat.HUB_VERSION.split(".")[0] == "0":  # huggingface-hub 0.x speaks requests, 1.x and on httpx
        import requests

        response = requests.Response()
        response.status_code = 401
    else:
        import httpx

        response = httpx.Response(
            401, request=httpx.Request("POST", "https://huggingface.co/api/repos/create")
        )
    hub.fail["create_repo"] = HfHubHTTPError(
        "401 Client Error: Unauthorized for url: x\nmore", response=response
    )
    assert main(["push", str(ds), "--repo-id", TARGET]) == 1
    err = _one_line_error(capsys)
    assert "401" in err and SECRET not in err
    assert hub.names() == ["create_repo"]


def test_dry_run_needs_no_token_and_contacts_nothing(ds, hub, monkeypatch, capsys):
    monkeypatch.delenv("HF_TOKEN", raising=False)
    res = push_dataset(ds, TARGET, dry_run=True, log=lambda s: None)
    assert set(res.files) == EXPECTED and not res.uploaded
    assert hub.calls == []


@pytest.mark.parametrize("repo_id", ["alice", "alice/b/c", "alice/bad name", "alice/a..b"])
def test_invalid_repo_ids_are_refused(ds, hub, token, capsys, repo_id):
    assert main(["push", str(ds), "--repo-id", repo_id]) == 1
    assert "repo-id" in _one_line_error(capsys)
    assert hub.calls == []
