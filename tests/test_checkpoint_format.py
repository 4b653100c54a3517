"""Checkpoint format 3: what config.json says is read as it is; files of older formats, and run folders
whose config no longer parses, are refused with one line that names the release that reads them."""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import pytest
import torch

from pixelds.learning.config import TrainConfig
from pixelds.learning.networks import (
    FCNConfig,
    build_network,
    load_network,
    load_weights,
    network_config,
    read_checkpoint_config,
    save_network,
)
from pixelds.typed_config import ConfigError, from_dict, to_dict


@pytest.fixture()
def saved(tmp_path) -> Path:
    torch.manual_seed(0)
    net = build_network(network_config("equi_unet", pixels=32, num_rotations=4, unet_channels=16))
    return save_network(net, tmp_path / "net")


def _edit(folder: Path, change) -> None:
    meta = json.loads((folder / "config.json").read_text())
    change(meta)
    (folder / "config.json").write_text(json.dumps(meta))


@pytest.mark.parametrize("version", [1, 2])
def test_a_checkpoint_of_an_older_format_is_refused_naming_the_release_that_reads_it(saved, version):
    _edit(saved, lambda meta: meta.update(format_version=version))
    with pytest.raises(ValueError, match=f"checkpoint format {version}, written by pixelds 0.1.0") as err:
        load_network(saved)
    assert "git checkout v0.1.0 (commit f4cf866) reads" in str(err.value) and "\n" not in str(err.value)


def test_a_network_config_that_lacks_a_field_is_refused_not_filled_in(saved):
    _edit(saved, lambda meta: meta["config"].pop("leak"))
    with pytest.raises(ValueError, match="network config lacks leak"):
        read_checkpoint_config(saved)


def test_a_removed_network_option_in_a_checkpoint_is_an_unknown_key(saved):
    _edit(saved, lambda meta: meta["config"].update(v1_activations=True))
    with pytest.raises(ValueError, match="v1_activations: unknown key"):
        load_network(saved)


def test_weights_load_only_into_a_network_with_the_same_slope(saved):
    config = read_checkpoint_config(saved)
    with pytest.raises(ValueError, match="set network.leak: 0.1"):
        load_weights(build_network(dataclasses.replace(config, leak=0.01)), saved)
    assert torch.equal(
        load_weights(build_network(config), saved).state_dict()["pick.head.conv.weights"],
        load_network(saved).state_dict()["pick.head.conv.weights"],
    )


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


def test_a_python_network_config_with_another_action_space_than_the_env_is_refused():
    with pytest.raises(ConfigError, match="differs from env"):
        TrainConfig(network=network_config("unet", pixels=64))
    assert TrainConfig(env=from_dict(TrainConfig, {"env": {"pixels": 64}}).env).network.pixels == 64


def test_a_committed_run_of_the_old_formats_is_another_config_and_a_current_one_is_its_recipe(tmp_path):
    """thesis_cpu/block_stacking ran on the format-1 network (its config.yaml has keys since removed);
    finetune/house_building_1's runs are the recipe's runs as it is now."""
    from pixelds.learning.recipes import load_recipe, resolve
    from pixelds.learning.run_dir import RunDir

    results = Path(__file__).parents[1] / "results"
    old = RunDir(shutil.copytree(results / "thesis_cpu/block_stacking/dagger/seed-0", tmp_path / "old"))
    assert not old.belongs_to(resolve(load_recipe("thesis_cpu/4.3_block_stacking"), "dagger", 0))
    current = RunDir(shutil.copytree(results / "finetune/house_building_1/base/seed-0", tmp_path / "new"))
    assert current.belongs_to(resolve(load_recipe("finetune/house_building_1"), None, 0))


def test_a_stored_run_config_without_an_option_added_since_reads_it_at_its_default(tmp_path):
    import yaml

    from pixelds.learning.run_dir import RunDir

    cfg = from_dict(TrainConfig, {"network": {"arch": "equi_unet"}, "augment": {"relayout": 0.0}})
    data = to_dict(cfg)
    del data["augment"]["relayout"]  # a run from before the option: it computed what the default does
    (tmp_path / "config.yaml").write_text(yaml.safe_dump(data))
    run = RunDir(tmp_path)
    assert run.belongs_to(cfg)
    assert not run.belongs_to(from_dict(TrainConfig, {"network": {"arch": "equi_unet", "leak": 0.01}}))
