"""Checkpoint format 2 and the format-1 checkpoints saved before it (tests/data/checkpoints_v1, written
by the format-1 code with the Q maps it computed on a fixed batch)."""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from pixelds.learning.config import TrainConfig
from pixelds.learning.networks import (
    EquiUNetConfig,
    FCNConfig,
    UNetConfig,
    build_network,
    load_network,
    load_weights,
    network_config,
    read_checkpoint_config,
    save_network,
)
from pixelds.typed_config import ConfigError, from_dict, to_dict

V1 = Path(__file__).parent / "data" / "checkpoints_v1"


@pytest.fixture(scope="module")
def expected():
    with np.load(V1 / "expected_q.npz") as z:
        return {k: torch.from_numpy(z[k]) for k in z.files}


@pytest.mark.parametrize("name", ["equi_unet_relu", "equi_unet_leaky", "unet", "fcn_inhand"])
def test_format_1_checkpoints_load_and_compute_what_they_computed(name, expected):
    net = load_network(V1 / name).eval()
    with torch.no_grad():
        q = net.q_all(expected["depth"], expected["in_hand"], expected["holding"])
    assert torch.allclose(q, expected[f"q_{name}"], atol=1e-5, rtol=1e-4)


def test_format_1_activations_map_onto_the_current_config():
    relu = read_checkpoint_config(V1 / "equi_unet_relu")
    leaky = read_checkpoint_config(V1 / "equi_unet_leaky")
    assert isinstance(relu, EquiUNetConfig) and relu.v1_activations and not relu.stage_head
    assert isinstance(leaky, EquiUNetConfig) and not leaky.v1_activations and leaky.stage_head
    assert isinstance(read_checkpoint_config(V1 / "unet"), UNetConfig)
    assert isinstance(read_checkpoint_config(V1 / "fcn_inhand"), FCNConfig)


def test_the_current_network_differs_from_the_format_1_one(expected):
    """The activation change is real: the same weights under the current design compute other maps."""
    v1 = load_network(V1 / "equi_unet_relu").eval()
    current = type(v1)(v1.config.replace(v1_activations=False))
    current.load_state_dict(v1.state_dict())
    with torch.no_grad():
        q = current.eval().q_all(expected["depth"], expected["in_hand"], expected["holding"])
    assert not torch.allclose(q, expected["q_equi_unet_relu"], atol=1e-3)


def test_a_reloaded_format_1_network_saves_as_format_2_with_the_same_meaning(tmp_path, expected):
    net = load_network(V1 / "equi_unet_relu").eval()
    folder = save_network(net, tmp_path / "again")
    meta = json.loads((folder / "config.json").read_text())
    assert meta["format_version"] == 2 and meta["config"]["v1_activations"] is True
    with torch.no_grad():
        q = load_network(folder).eval().q_all(expected["depth"], expected["in_hand"], expected["holding"])
    assert torch.allclose(q, expected["q_equi_unet_relu"], atol=1e-5, rtol=1e-4)


def test_network_fields_added_since_a_config_was_saved_read_as_their_value_then(tmp_path):
    from pixelds.learning.config import upgrade_stored_config
    from pixelds.learning.networks.checkpoint import pin_saved_defaults

    assert pin_saved_defaults({"arch": "equi_unet"})["leak"] == 0.01
    assert pin_saved_defaults({"arch": "equi_unet", "leak": 0.1})["leak"] == 0.1
    assert "leak" not in pin_saved_defaults({"arch": "unet"})
    assert upgrade_stored_config({"network": {"arch": "equi_unet"}})["network"]["leak"] == 0.01
    folder = save_network(load_network(V1 / "equi_unet_leaky"), tmp_path / "saved")
    meta = json.loads((folder / "config.json").read_text())
    del meta["config"]["leak"]
    (folder / "config.json").write_text(json.dumps(meta))
    assert read_checkpoint_config(folder).leak == 0.01
    # Its weights go only into a network with that slope (a recipe's init: builds one from the recipe).
    at_default = dataclasses.replace(read_checkpoint_config(folder), leak=0.1)
    with pytest.raises(ValueError, match="set network.leak: 0.01"):
        load_weights(build_network(at_default), folder)
    load_weights(build_network(dataclasses.replace(at_default, leak=0.01)), folder)


def test_format_1_ablation_options_are_refused_with_a_reason(tmp_path):
    for change, match in (
        ({"context_cnn": 16}, "context_cnn"),
        ({"film_after_relu": True, "leaky_relu": 0.0}, "no longer supported"),
    ):
        folder = shutil.copytree(V1 / "equi_unet_relu", tmp_path / f"c{len(change)}{match[:3]}")
        meta = json.loads((folder / "config.json").read_text())
        meta["config"].update(change)
        (folder / "config.json").write_text(json.dumps(meta))
        with pytest.raises(ValueError, match=match):
            load_network(folder)


def test_one_config_class_per_architecture_rejects_the_others_keys():
    assert isinstance(network_config("fcn_dynamic"), FCNConfig)
    with pytest.raises(ValueError, match="network.unet_channels: unknown key"):
        network_config("fcn_dynamic", unet_channels=8)
    with pytest.raises(ValueError, match="network.rotation_mode: unknown key"):
        network_config("unet", rotation_mode="loop")
    with pytest.raises(ValueError, match="multiple of 2 \\* num_rotations"):
        network_config("equi_unet", unet_channels=24)


def test_the_recipe_network_takes_the_env_action_space_and_only_from_there():
    cfg = from_dict(TrainConfig, {"env": {"pixels": 64, "num_rotations": 4}, "network": {"arch": "unet"}})
    assert (cfg.network.pixels, cfg.network.num_rotations, cfg.network.in_hand_size) == (64, 4, 24)
    assert "pixels" not in to_dict(cfg)["network"]
    assert from_dict(TrainConfig, to_dict(cfg)) == cfg  # what a run folder stores reads back the same
    with pytest.raises(ConfigError, match="network.pixels: set env.pixels"):
        from_dict(TrainConfig, {"network": {"arch": "unet", "pixels": 64}})
    with pytest.raises(ConfigError, match="env.pixels: expected an integer"):
        from_dict(TrainConfig, {"env": {"pixels": "64"}})


def test_weights_load_only_into_a_network_with_the_same_activations():
    from pixelds.learning.networks import build_network, load_weights

    current = build_network(read_checkpoint_config(V1 / "equi_unet_relu").replace(v1_activations=False))
    with pytest.raises(ValueError, match="set network.v1_activations: true"):
        load_weights(current, V1 / "equi_unet_relu")
    v1 = build_network(read_checkpoint_config(V1 / "equi_unet_relu"))
    assert load_weights(v1, V1 / "equi_unet_relu") is v1


def test_run_folders_written_before_format_2_compare_as_the_network_they_trained(tmp_path):
    """A committed thesis_cpu run folder (config.yaml of the format-1 code): it is the recipe's run
    with the format-1 network, not the recipe's run today."""
    from pixelds.learning.recipes import load_recipe, resolve
    from pixelds.learning.run_dir import RunDir

    folder = Path(__file__).parents[1] / "results/thesis_cpu/block_stacking/dagger/seed-0"
    run = RunDir(shutil.copytree(folder, tmp_path / "run"))
    recipe = "thesis_cpu/4.3_block_stacking"
    assert not run.belongs_to(resolve(load_recipe(recipe), "dagger", 0))
    assert run.belongs_to(resolve(load_recipe(recipe, ["network.v1_activations=true"]), "dagger", 0))


def test_a_python_network_config_with_another_action_space_than_the_env_is_refused():
    with pytest.raises(ConfigError, match="differs from env"):
        TrainConfig(network=network_config("unet", pixels=64))
    assert TrainConfig(env=from_dict(TrainConfig, {"env": {"pixels": 64}}).env).network.pixels == 64


def test_run_folders_written_before_per_algorithm_temperatures_compare_as_what_they_ran(tmp_path):
    """They hold temperature 1.0 for every algorithm: DAgger's own (so still the recipe's run), not
    ADET+Q*'s own 0.1 (so the recipe's run today is another one)."""
    from pixelds.learning.algorithms import ALGORITHMS
    from pixelds.learning.recipes import load_recipe, resolve
    from pixelds.learning.run_dir import RunDir

    assert ALGORITHMS["adet_qstar"].temperature == 0.1 and ALGORITHMS["dagger"].temperature == 1.0
    recipe, v1 = "thesis_cpu/4.3_block_stacking", "network.v1_activations=true"
    root = Path(__file__).parents[1] / "results/thesis_cpu/block_stacking"
    run = RunDir(shutil.copytree(root / "adet_qstar/seed-0", tmp_path / "adet_qstar"))
    assert not run.belongs_to(resolve(load_recipe(recipe, [v1]), "adet_qstar", 0))
    assert run.belongs_to(resolve(load_recipe(recipe, [v1, "algo.temperature=1.0"]), "adet_qstar", 0))
    dagger = RunDir(shutil.copytree(root / "dagger/seed-0", tmp_path / "dagger"))
    assert dagger.belongs_to(resolve(load_recipe(recipe, [v1, "algo.temperature=1.0"]), "dagger", 0))


def test_a_run_folder_saved_before_the_slope_existed_belongs_only_to_its_own_network(tmp_path):
    import yaml

    from pixelds.learning.run_dir import RunDir

    def config(**network):
        return from_dict(TrainConfig, {"network": {"arch": "equi_unet", **network}})

    def saved(**network):  # a run folder from before network.leak existed
        folder = tmp_path / f"run-{len(list(tmp_path.iterdir()))}"
        folder.mkdir()
        data = to_dict(config(**network))
        del data["network"]["leak"]
        (folder / "config.yaml").write_text(yaml.safe_dump(data))
        return RunDir(folder)

    old = saved()
    assert old.belongs_to(config(leak=0.01)) and not old.belongs_to(config())
    # Format-1 activations are plain ReLUs: no slope to disagree on.
    assert saved(v1_activations=True).belongs_to(config(v1_activations=True))
