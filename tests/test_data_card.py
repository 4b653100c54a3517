"""pixelds card: every placeholder filled, every number true to the dataset, a real preview picture,
and a renderer that refuses to leave a hole in a card."""

from __future__ import annotations

import copy
import json
import re
import shlex
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from pixelds.cli.main import main
from pixelds.data.cards.card import (
    TEMPLATES_DIR,
    TemplateError,
    build_values,
    card_marker,
    compute_stats,
    equivalent_command,
    fill_placeholders,
    load_dataset_meta,
    render_card,
    render_template,
    write_card,
)
from pixelds.data.features import DEPTH_MAPS, feature_table
from pixelds.data.generate import generate
from pixelds.data.spec import GenerationSpec
from pixelds.tasks.catalog import TASKS, get_task

SPEC = GenerationSpec(task="block_stacking", env={"num_cubes": 3}, seed_start=3)  # seeds 3..10: 9 is valid
N = 8
COMMAND = "pixelds generate --config num_cubes=3 --episodes 8 --seed-start 3 --out '/data/my sets/bs3'"


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("card") / "ds"
    generate(SPEC, N, root, workers=1, progress=False, command=COMMAND)
    return root


@pytest.fixture(scope="module")
def carded(dataset) -> tuple[Path, str]:
    assert main(["card", str(dataset)]) == 0
    return dataset, (dataset / "README.md").read_text()


def _meta(root: Path) -> dict:
    return json.loads((root / "meta/pixelds.json").read_text())


def _table_value(text: str, label: str) -> str:
    m = re.search(rf"^\| {re.escape(label)} \| (.+?) \|$", text, re.MULTILINE)
    assert m, f"no row {label!r}"
    return m.group(1)


def _int(s: str) -> int:
    return int(s.replace(",", ""))


def _episodes_from_parquet(root: Path) -> tuple[list[int], list[int]]:
    """Actions per episode and tau* at reset, read independently of pixelds.data.cards.card."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset("local/block_stacking", root=root)
    frames = ds.hf_dataset.with_format(None)
    ep = np.asarray(frames["episode_index"])
    fi = np.asarray(frames["frame_index"])
    tau = np.asarray(frames["tau_star"]).reshape(-1)
    lengths = [int((ep == e).sum()) - 1 for e in range(ds.num_episodes)]
    tau0 = [int(tau[(ep == e) & (fi == 0)][0]) for e in range(ds.num_episodes)]
    return lengths, tau0


# ----------------------------------------------------------------------------- the rendered card
def test_card_command_writes_card_and_preview_atomically(carded):
    root, text = carded
    assert "{{" not in text and "}}" not in text
    assert (root / "preview.png").is_file()
    assert "](preview.png)" in text
    assert not [p.name for p in root.iterdir() if p.name.startswith(".") and p.name != ".pixelds"]


def test_front_matter_is_valid_hub_metadata(carded):
    from huggingface_hub import DatasetCard

    _, text = carded
    front = yaml.safe_load(text.split("---\n")[1])
    assert front["license"] == "mit"
    assert front["task_categories"] == ["robotics"]
    assert {"LeRobot", "pixelds", "block_stacking"} <= set(front["tags"])
    assert front["configs"] == [{"config_name": "default", "data_files": "data/*/*.parquet"}]
    assert front["size_categories"] == ["n<1K"]
    # README.md is in huggingface_hub's own serialisation, so the card lerobot uploads is identical.
    assert str(DatasetCard(text)) == text


def test_numbers_match_the_dataset(carded):
    root, text = carded
    meta = _meta(root)
    lengths, tau0 = _episodes_from_parquet(root)
    assert _int(_table_value(text, "Episodes")) == meta["counts"]["episodes"] == N == len(lengths)
    assert _int(_table_value(text, "Frames")) == meta["counts"]["frames"] == sum(lengths) + N
    assert _int(_table_value(text, "Actions (decision steps)")) == sum(lengths)
    train, valid = (_int(s) for s in _table_value(text, "Train / valid episodes").split(" / "))
    assert (
        (train, valid)
        == (len(meta["split"]["train_episodes"]), len(meta["split"]["valid_episodes"]))
        == (7, 1)
    )
    row = re.search(
        r"^\| min \| mean \| max \|\n\|---\|---\|---\|\n\| (\S+) \| (\S+) \| (\S+) \|$", text, re.M
    )
    assert row and (int(row[1]), float(row[2]), int(row[3])) == (
        min(lengths),
        round(float(np.mean(lengths)), 2),
        max(lengths),
    )
    hist = dict(re.findall(r"^\| (-?\d+) \| (\d+) \| \d+% \|$", text, re.M))
    assert {int(k): int(v) for k, v in hist.items()} == {t: tau0.count(t) for t in set(tau0)}
    assert _table_value(text, "Attempts (seeds tried)") == str(meta["expert"]["attempts"])
    assert _table_value(text, "Successes") == str(meta["expert"]["successes"])
    assert _table_value(text, "Success rate") == f"{100 * meta['expert']['success_rate']:.1f}%"
    assert meta["digest"]["value"] in text
    assert f"`[{meta['seeds']['start']}, {meta['seeds']['stop']})`" in text
    assert meta["split"]["rule"] in text
    size = sum(p.stat().st_size for d in ("data", "meta") for p in (root / d).rglob("*") if p.is_file())
    unit = next(u for u, k in (("MiB", 2**20), ("KiB", 2**10)) if size >= k)
    scale = {"MiB": 2**20, "KiB": 2**10}[unit]
    assert f"{size / scale:.1f} {unit}" in _table_value(text, "Size on disk")


def test_command_citation_features_and_loading_are_on_the_card(carded):
    root, text = carded
    assert f"```bash\n{COMMAND}\n```" in text
    for needle in (
        "@mastersthesis",
        "Dian Wang",
        "Imitation Learning with Pixel-Wise Robotic End Effector Action Parametrization",
        "Northeastern University",
        "2019",
    ):
        assert needle in text
    for name, (dtype, shape, _, desc) in feature_table(90, 24).items():
        desc = desc.replace("|", chr(92) + "|")
        if name in DEPTH_MAPS:  # stored as a depth-map image
            name, dtype, shape, desc = (
                DEPTH_MAPS[name],
                "image (depth map)",
                (*shape, 1),
                f"{desc}; float32 TIFF, metres",
            )
        assert f"| `{name}` | {dtype} | {shape} | {desc} |" in text
    assert 'frame["observation.images.depth"].shape  # torch.Size([1, 90, 90]), metres' in text
    assert 'LeRobotDataset("YOUR_HF_USER/pixelds-block_stacking", depth_output_unit="m")' in text
    assert "from lerobot.datasets.lerobot_dataset import LeRobotDataset" in text
    assert 'datasets.load_dataset(\n    "parquet", data_files="hf://datasets/' in text
    assert get_task("block_stacking", num_cubes=3).description in text
    assert card_marker(text)["digest"] == _meta(root)["digest"]["value"]


def test_preview_is_a_png_of_the_first_episode(carded):
    from PIL import Image

    root, _ = carded
    with Image.open(root / "preview.png") as im:
        im.verify()
    with Image.open(root / "preview.png") as im:
        assert im.format == "PNG" and im.width > 2 * im.height > 100


def test_card_is_deterministic_and_out_puts_the_preview_beside_it(dataset, carded, tmp_path):
    _, text = carded
    assert render_card(dataset) == text
    out = tmp_path / "elsewhere" / "CARD.md"
    assert main(["card", str(dataset), "--out", str(out), "--repo-id", "alice/bs3"]) == 0
    assert (tmp_path / "elsewhere/preview.png").is_file()
    other = out.read_text()
    assert 'LeRobotDataset("alice/bs3", depth_output_unit="m")' in other
    assert "hf://datasets/alice/bs3/data" in other
    assert (dataset / "README.md").read_text() == text  # the dataset's own card untouched


def test_card_refuses_what_is_not_a_dataset_in_one_line(tmp_path, dataset, capsys):
    assert main(["card", str(tmp_path)]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "meta/info.json is missing" in err
    broken = tmp_path / "broken"
    shutil.copytree(dataset, broken)
    (broken / ".pixelds/swap.json").write_text("{}")
    assert main(["card", str(broken)]) == 1
    assert "interrupted merge" in capsys.readouterr().err


def test_api_made_dataset_gets_an_equivalent_command(dataset):
    import argparse

    from pixelds.cli import generate as generate_cli
    from pixelds.env.config import parse_overrides

    info, meta = load_dataset_meta(dataset)
    meta = copy.deepcopy(meta)
    meta["command"] = ""
    values = build_values(info, meta, compute_stats(dataset, info, meta))
    assert "Python API" in values["command_note"]
    assert values["command"] == equivalent_command(meta)
    parser = argparse.ArgumentParser()
    generate_cli.add_arguments(parser)
    words = shlex.split(values["command"])
    assert words[:2] == ["pixelds", "generate"]
    args = parser.parse_args(words[2:])
    assert (args.task, args.episodes, args.seed_start, args.keep_failures) == ("block_stacking", N, 3, False)
    assert parse_overrides(args.config) == SPEC.env


# ----------------------------------------------------------------------------- templates and renderer
@pytest.mark.parametrize("task", sorted(TASKS))
def test_every_task_template_renders_completely(dataset, task):
    info, meta = load_dataset_meta(dataset)
    stats = compute_stats(dataset, info, meta)
    meta = copy.deepcopy(meta)
    meta["generation"].update(task=task, env={} if task != "block_stacking" else {"num_cubes": 3})
    meta["task_description"] = get_task(task, **meta["generation"]["env"]).description
    text = render_template(f"{task}.md", build_values(info, meta, stats, repo_id="alice/x"))
    assert "{{" not in text and "}}" not in text
    assert text.startswith("---\nlicense: mit\n")
    assert f"- {task}\n" in text and get_task(task).env_id in text and meta["task_description"] in text
    assert "## Features" in text and "@mastersthesis" in text  # the shared body is included


def test_missing_or_malformed_placeholders_raise():
    assert fill_placeholders("a {{ b }} c {{d}}", {"b": 1, "d": "x{{y}}"}) == "a 1 c x{{y}}"
    with pytest.raises(TemplateError, match="no value for placeholder.*b"):
        fill_placeholders("a {{b}}", {})
    with pytest.raises(TemplateError, match="no value"):
        fill_placeholders("a {{b}}", {"b": None})
    for bad in ("{{b c}}", "a }} b", "a {{ b", "{{}}", "{{> _body.md}}"):
        with pytest.raises(TemplateError):
            fill_placeholders(bad, {"b": 1, "c": 2})


def test_template_with_a_missing_value_raises_and_writes_nothing(dataset, tmp_path):
    templates = tmp_path / "templates"
    shutil.copytree(TEMPLATES_DIR, templates)
    body = (templates / "_body.md").read_text()
    (templates / "_body.md").write_text(body + "\nSponsor: {{sponsor}}\n")
    with pytest.raises(TemplateError, match="sponsor"):
        render_card(dataset, templates_dir=templates)
    out = tmp_path / "out" / "README.md"
    with pytest.raises(TemplateError):
        write_card(dataset, out=out, templates_dir=templates)
    assert not out.exists()


def test_includes_must_exist_and_not_loop(tmp_path):
    (tmp_path / "a.md").write_text("A {{> b.md}}")
    (tmp_path / "b.md").write_text("B {{> a.md}}")
    (tmp_path / "c.md").write_text("C {{> nope.md}}")
    with pytest.raises(TemplateError, match="loop"):
        render_template("a.md", {}, tmp_path)
    with pytest.raises(TemplateError, match="nope.md"):
        render_template("c.md", {}, tmp_path)
    with pytest.raises(TemplateError, match="no card template"):
        render_template("../a.md", {}, tmp_path)
