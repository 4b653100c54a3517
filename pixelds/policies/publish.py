"""Publish a trained policy on the Hugging Face Hub: the network a run reports, as a LeRobot-style policy
repo (``config.json`` of type ``pixelds`` + ``model.safetensors``) with a model card, the resolved
recipe, the held-out evaluation, the metrics and the learning curve.

The token rules are those of dataset pushes (:func:`pixelds.data.hub.check_token`): huggingface_hub
finds the token itself, pixelds only checks that there is one before anything is created.
"""

from __future__ import annotations

import json
import shutil
import tempfile
from pathlib import Path

import yaml

from pixelds.data.cards.card import DEFAULT_LICENSE, check_license
from pixelds.data.hub import PushResult, check_repo_id, check_token
from pixelds.errors import PixeldsError
from pixelds.learning.run_dir import RunDir, find_network

from .card import CardFacts, dataset_facts, load_yaml, render_card

CURVE_NAME = "learning_curve.png"


def _reported_eval(run: Path) -> dict:
    info_path = run / "eval_info.json"
    if not (run / "config.yaml").is_file():
        raise PixeldsError(f"{run}: not a run folder (no config.yaml); push a folder made by pixelds train")
    if not info_path.is_file():
        raise PixeldsError(
            f"{run}: no eval_info.json: the run has not finished the held-out evaluation the card reports"
        )
    info = json.loads(info_path.read_text())
    if not info.get("n_episodes"):
        raise PixeldsError(f"{run}: the run made no held-out evaluation (eval.final_episodes: 0)")
    return info


def _check_reported(run: Path, info: dict, folder: Path) -> None:
    """The network found in the run must be the one eval_info.json evaluated."""
    reported = Path(info.get("checkpoint", ""))
    part = info.get("network") or ("best" if reported.name == "best" else "last")
    want = (reported.name, "network") if part == "last" else (reported.parent.name, part)
    if folder.parts[-2:] != want:
        raise PixeldsError(
            f"{run}: its latest checkpoint ({folder.relative_to(run)}) is not the network eval_info.json "
            f"reports ({reported}); was the run trained further after its evaluation?"
        )


def save_lerobot_policy(folder: str | Path, out: str | Path, task: str | None = None):
    """The network in ``folder`` as a LeRobot policy folder ``out`` (``config.json`` of type ``pixelds``,
    ``model.safetensors``, the processors); the network and its task (``task`` where the network's
    config.json names none)."""
    from pixelds.learning.networks import load_network
    from pixelds.learning.networks.checkpoint import network_meta

    from .configuration_pixelds import PixeldsConfig
    from .modeling_pixelds import PixeldsPolicy

    folder, out = Path(folder), Path(out)
    stored = json.loads((folder / "config.json").read_text())
    net = load_network(folder)
    task = stored.get("task") or task
    out.mkdir(parents=True, exist_ok=True)
    meta = network_meta(net, task, stored.get("env"), stored.get("run"))
    policy = PixeldsPolicy(PixeldsConfig.from_meta(meta))
    policy.network.load_state_dict(net.state_dict())
    policy.save_pretrained(out)  # through LeRobot's HubMixin
    return net, task


def stage_policy(
    run: str | Path,
    out: str | Path,
    repo_id: str,
    license: str = DEFAULT_LICENSE,
    dataset_repo_id: str | None = None,
) -> list[str]:
    """Write the files of the policy repo for ``run`` into ``out``; the repo paths, sorted."""
    check_license(license)
    from pixelds.learning.algorithms import ALGORITHMS
    from pixelds.learning.plotting import group_runs, load_run, plot_curves

    run, out = Path(run).expanduser(), Path(out)
    info = _reported_eval(run)
    folder = find_network(run, warn=False)  # refused below instead
    _check_reported(run, info, folder)
    train_config = load_yaml(run / "config.yaml")
    net, task = save_lerobot_policy(folder, out, task=train_config.get("task"))
    (out / "train_config.yaml").write_text(yaml.safe_dump(train_config, sort_keys=False))
    shutil.copy(run / "eval_info.json", out / "eval_info.json")
    curve = None
    if RunDir(run).metrics_path.is_file():
        shutil.copy(RunDir(run).metrics_path, out / "metrics.csv")
        groups = group_runs([load_run(run)])
        metric = "eval" if any(r.eval_points for rs in groups.values() for r in rs) else "loss"
        plot_curves(groups, out / CURVE_NAME, metric=metric, title=f"{repo_id}: {task}")
        curve = CURVE_NAME

    datasets = dataset_facts(train_config)
    if dataset_repo_id:
        check_repo_id(dataset_repo_id)
        if len(datasets) != 1:
            raise PixeldsError(
                f"--dataset names the run's dataset, and {run} trained from {len(datasets)} datasets"
            )
        datasets = [{**datasets[0], "repo_id": dataset_repo_id, "hub": True}]
    episodes = info.get("episodes") or []
    state = info.get("state") or {}
    algorithm = ALGORITHMS[str((train_config.get("algo") or {}).get("name"))]
    facts = CardFacts(
        repo_id=repo_id,
        task=task,
        arch=net.config.arch,
        num_parameters=net.num_parameters(),
        algo=algorithm.name,
        success=float(info["pc_success"]),
        episodes=int(info["n_episodes"]),
        seed_start=min((e["seed"] for e in episodes), default=0),
        expert_success=(info.get("expert") or {}).get("pc_success"),
        selection=info.get("selection"),
        datasets=datasets,
        online_episodes=int(state.get("episode", 0)),
        updates=int(state.get("updates", 0)),
        wall_s=info.get("wall_s"),
        recipe_name=str(train_config.get("name", "")),
        license=license,
        imitates=algorithm.imitation is not None or bool(datasets),
        value_term=algorithm.value is not None,
        has_metrics=curve is not None,
    )
    (out / "README.md").write_text(render_card(facts, train_config, curve))
    return sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file())


def push_policy(
    run: str | Path,
    repo_id: str,
    *,
    private: bool = False,
    branch: str | None = None,
    license: str | None = None,
    dataset_repo_id: str | None = None,
    dry_run: bool = False,
    log=print,
) -> PushResult:
    """Publish the network ``run`` reports as the Hub model ``repo_id``; ``dry_run`` stages and lists the
    files (and prints the card) without a token or a connection."""
    check_repo_id(repo_id)
    if branch is not None and (not branch.strip() or branch != branch.strip()):
        raise ValueError(f"invalid --branch {branch!r}")
    if not dry_run:
        check_token()
    with tempfile.TemporaryDirectory(prefix="pixelds-policy-") as tmp:
        files = stage_policy(run, tmp, repo_id, license or DEFAULT_LICENSE, dataset_repo_id)
        size = sum((Path(tmp) / f).stat().st_size for f in files)
        result = PushResult(repo_id, branch, files, size, card_rendered=True, repo_type="model")
        if dry_run:
            result.notes.append((Path(tmp) / "README.md").read_text())
            return result
        from huggingface_hub import HfApi

        from pixelds.data import lerobot_compat as compat

        api = HfApi()
        log(f"uploading {len(files)} files ({size / 2**20:.1f} MiB) to {result.url}")
        try:
            api.create_repo(repo_id=repo_id, repo_type="model", private=private, exist_ok=True)
            if branch:
                api.create_branch(repo_id=repo_id, repo_type="model", branch=branch, exist_ok=True)
            api.upload_folder(
                repo_id=repo_id,
                repo_type="model",
                folder_path=tmp,
                revision=branch,
                commit_message=f"pixelds policy: {Path(run).resolve().name}",
            )
        except compat.hub_errors() as exc:
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise PixeldsError(f"upload to {repo_id} failed: {first}") from None
        result.uploaded = True
    return result
