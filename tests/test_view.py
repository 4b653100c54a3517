"""pixelds view: one dataset episode as a self-contained HTML page, with a policy's view of each state."""

from __future__ import annotations

import base64
import html
import io
import math
import re
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from pixelds.cli.main import main
from pixelds.data.generate import generate
from pixelds.data.reading import read_episode
from pixelds.data.spec import GenerationSpec
from pixelds.errors import PixeldsError
from pixelds.learning.networks import build_network, network_config
from pixelds.policies.loading import Policy
from pixelds.viz.view import episode_page, write_page


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("view") / "ds"
    generate(GenerationSpec(task="block_stacking", env={"num_cubes": 2}), 3, root, workers=1, progress=False)
    return root


@pytest.fixture(scope="module")
def policy() -> Policy:
    import torch

    torch.manual_seed(0)
    net = build_network(network_config("unet", unet_channels=8)).eval()
    return Policy(network=net, task="block_stacking", env_config={"num_cubes": 2}, source="test-net")


def _frames(dataset: Path, episode: int) -> dict:
    import json

    info = json.loads((dataset / "meta/info.json").read_text())
    return read_episode(dataset, info, episode)


def _images(page: str) -> list[np.ndarray]:
    uris = re.findall(r'src="data:image/png;base64,([^"]+)"', page)
    return [np.asarray(Image.open(io.BytesIO(base64.b64decode(u)))) for u in uris]


def test_page_shows_every_step_with_its_actions_and_pictures(dataset):
    f = _frames(dataset, 1)
    n = len(f["tau_star"])
    page = episode_page(dataset, 1)
    assert page.count('<section class="step"') == n
    for t in range(n - 1):
        r, c, rot = (int(v) for v in f["action"][t])
        assert f"({r}, {c}, {rot})" in page
    images = _images(page)
    assert len(images) == 2 * n  # heightmap + in-hand per step
    assert images[0].shape == (90, 90, 3) and images[1].shape == (24, 24, 3)
    assert f"tau*</th><td>{int(f['tau_star'][0, 0])}<" in page
    assert "goal reached" in page and "http" not in page  # self-contained: nothing to fetch


def test_policy_view_is_the_policys_greedy_action_on_each_stored_state(dataset, policy):
    f = _frames(dataset, 0)
    page = episode_page(dataset, 0, policy)
    n = len(f["tau_star"])
    assert len(_images(page)) == 3 * n  # + the Q map
    shown = re.findall(r"<th>policy</th><td>\((\d+), (\d+), (\d+)\)", page)
    assert len(shown) == n
    agree = 0
    for t in range(n):
        obs = {"depth": f["observation.depth"][t], "in_hand": f["observation.in_hand"][t],
               "holding": bool(f["observation.state"][t, 0] > 0.5)}  # fmt: skip
        want = policy.act(obs)
        assert tuple(int(v) for v in shown[t]) == tuple(int(v) for v in want)
        expert = f["action_expert"][t]
        agree += bool((expert >= 0).all() and np.array_equal(want, expert))
    labelled = int((f["action_expert"] >= 0).all(axis=1).sum())
    assert f"the expert's in {agree} of {labelled} states" in html.unescape(page)


class ExpertLike:
    """A policy whose Q map peaks at the dataset's expert action in every stored state."""

    def __init__(self, policy: Policy, frames: dict) -> None:
        self.task, self.network, self.source = policy.task, policy.network, "expert-like"
        depth, labels = frames["observation.depth"], frames["action_expert"]
        self.labels = {depth[t].tobytes(): labels[t] for t in range(len(depth))}

    def q_values(self, obs: dict) -> np.ndarray:
        q = np.zeros((8, 90, 90), dtype=np.float32)
        row, col, rot = self.labels[obs["depth"].tobytes()]
        if row >= 0:
            q[rot, row, col] = 5.0
        return q


def test_a_policy_that_agrees_with_the_expert_is_shown_agreeing(dataset, policy):
    f = _frames(dataset, 2)
    page = html.unescape(episode_page(dataset, 2, ExpertLike(policy, f)))
    labelled = int((f["action_expert"] >= 0).all(axis=1).sum())
    assert f"the expert's in {labelled} of {labelled} states" in page
    assert page.count("rank 1 of 64,800") == labelled and page.count("(agrees)") == labelled
    p = math.exp(5) / (math.exp(5) + 64_799)
    assert f"softmax p {p:.3f}" in page


def test_mismatched_policy_bad_episode_and_folder_are_one_line_errors(dataset, policy, tmp_path, capsys):
    other = Policy(network=policy.network, task="house_building_1", source="x")
    with pytest.raises(PixeldsError, match="trained on 'house_building_1'"):
        episode_page(dataset, 0, other)
    small = build_network(network_config("unet", unet_channels=8, pixels=64))
    with pytest.raises(PixeldsError, match="action space differs"):
        episode_page(dataset, 0, Policy(network=small, task="block_stacking", source="y"))
    assert main(["view", str(dataset), "--episode", "7", "--out", str(tmp_path / "v.html")]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no episode 7" in err
    with pytest.raises(PixeldsError, match="does not exist"):
        write_page(dataset, tmp_path / "missing" / "v.html", 0)
    out = tmp_path / "v.html"
    assert main(["view", str(dataset), "--episode", "2", "--out", str(out)]) == 0
    assert out.read_text().startswith("<!doctype html>")
