"""The model card of a published policy: YAML front matter the Hub reads (library, tags, datasets, the
held-out success as model-index) and a body that says what the network does, how well, how it was
trained and how to load it."""

from __future__ import annotations

import importlib.metadata
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from pixelds.learning.plotting import wilson

LEROBOT_NOTES = """\
- works: `PixeldsPolicy.from_pretrained(REPO_ID)` (LeRobot's own loader; importing it with
  `from pixelds.policies import PixeldsPolicy` registers the type),
  `lerobot.policies.factory.get_policy_class("pixelds")`, `select_action` and `forward` on a batch
  from LeRobot's DataLoader over a pixelds dataset (`observation.images.depth`,
  `observation.images.in_hand`, `observation.state`; heights in metres, so on lerobot 0.6+ open the
  dataset with `depth_output_unit="m"`);
- does not: `lerobot-eval` and `lerobot-record` (the tasks are PyBullet scenes of pixelds, not LeRobot
  environments or robots) and LeRobot's pre/post-processors (the network takes raw heights in metres,
  nothing is normalised); `lerobot-train` has not been tried (use `pixelds train`)."""


@dataclass
class CardFacts:
    """Everything the card states, gathered from the run folder."""

    repo_id: str
    task: str
    arch: str
    num_parameters: int
    algo: str
    success: float  # percent
    episodes: int
    seed_start: int
    expert_success: float | None
    selection: dict | None
    datasets: list[dict]  # {"path", "repo_id", "hub", "digest", "episodes", "max_episodes", "split"}
    online_episodes: int
    updates: int
    wall_s: float | None
    recipe_name: str
    license: str
    imitates: bool = True  # the algorithm has an imitation term (or the run pre-filled demonstrations)
    value_term: bool = False  # the algorithm regresses a value (TD or Q*)
    has_metrics: bool = True

    @property
    def ci(self) -> tuple[float, float]:
        lo, hi = wilson(round(self.success * self.episodes / 100), self.episodes)
        return 100 * lo, 100 * hi


def _version(dist: str) -> str:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


def front_matter(f: CardFacts) -> str:
    from huggingface_hub import EvalResult, ModelCardData

    hub_datasets = [d["repo_id"] for d in f.datasets if d.get("hub")]
    data = ModelCardData(
        library_name="pixelds",
        license=f.license,
        pipeline_tag="robotics",
        tags=["pixelds", "lerobot", "robotics", "pick-and-place"]
        + (["imitation-learning"] if f.imitates else [])
        + (["reinforcement-learning"] if f.value_term else [])
        + [f.task.replace("_", "-")],
        datasets=hub_datasets or None,
        model_name=f.repo_id,
        eval_results=[
            EvalResult(
                task_type="robotics",
                task_name=f"{f.task} (PyBullet, top-down heightmap)",
                dataset_type="pixelds-heldout-seeds",
                dataset_name=f"{f.task} held-out seeds {f.seed_start}..{f.seed_start + f.episodes - 1}",
                metric_type="success_rate",
                metric_name="held-out success (%)",
                metric_value=round(f.success, 2),
            )
        ],
    )
    return f"---\n{data.to_yaml()}\n---\n"


def render_card(f: CardFacts, train_config: dict[str, Any], curve: str | None) -> str:
    lo, hi = f.ci
    expert = f"{f.expert_success:.1f}%" if f.expert_success is not None else "not measured"
    lines = [
        front_matter(f),
        f"# {f.repo_id}",
        "",
        f"A pixel-wise pick/place policy for pixelds' **{f.task}** task: a `{f.arch}` Q-map network "
        f"({f.num_parameters:,} parameters) that scores every pixel and gripper rotation of the top-down "
        f"heightmap and acts greedily. Trained with `{f.algo}` by pixelds.",
        "",
        "## Held-out success",
        "",
        "| task | success | 95% CI (Wilson) | test episodes | seeds | expert on the same seeds |",
        "|---|---|---|---|---|---|",
        f"| {f.task} | **{f.success:.1f}%** | {lo:.1f}-{hi:.1f}% | {f.episodes} | "
        f"{f.seed_start}..{f.seed_start + f.episodes - 1} | {expert} |",
        "",
        "Test seeds are never used by a dataset or a training episode.",
    ]
    if f.selection:
        s = f.selection
        lines += [
            f"This is the best network on {s['valid_episodes']} selection seeds (from "
            f"{s['valid_seed_start']}), taken after {s['updates']} updates / online episode {s['episode']}; "
            f"the run's last network made {s['last_pc_success']:.1f}% on the test seeds.",
        ]
    else:
        lines.append("This is the run's last network (no selection on separate seeds).")
    lines += ["", "## Training", ""]
    if curve:
        lines += [f"![learning curve]({curve})", ""]
    lines += [
        f"- recipe `{f.recipe_name}`, resolved in full in [`train_config.yaml`](train_config.yaml); "
        f"{f.updates} updates, {f.online_episodes} online episodes"
        + (f", {f.wall_s / 60:.1f} min" if f.wall_s else ""),
    ]
    for d in f.datasets:
        if d.get("hub"):
            where = f"[{d['repo_id']}](https://huggingface.co/datasets/{d['repo_id']})"
            where += f", content digest `sha256:{d['digest']}`" if d.get("digest") else ""
        elif d.get("digest"):
            where = f"local `{d['path']}`, content digest `sha256:{d['digest']}`"
        else:
            where = f"`{d['path']}` (a Hub dataset id, or a folder that is not on the publishing machine)"
        size = f", {d['episodes']} episodes" if d.get("episodes") else ""
        every = d.get("split") == "all"
        if d.get("max_episodes"):
            used = f" (at most {d['max_episodes']}{'' if every else ' train-split'} episodes used)"
        else:
            used = " (all episodes used, valid split included)" if every else ""
        lines.append(f"- demonstrations: {where}{size}{used}")
    if not f.datasets:
        lines.append("- no demonstrations: learned online from scratch")
    lines += [
        f"- pixelds {_version('pixelds')}, lerobot {_version('lerobot')}, torch {_version('torch')}",
        "- reproduce: `pixelds train train_config.yaml --out RUN` (datasets with a `generate` section are "
        "generated first)",
        "",
        "## Use",
        "",
        "```python",
        "import pixelds",
        "",
        f'policy = pixelds.load_policy("{f.repo_id}")',
        "env = policy.make_env()",
        "obs, info = env.reset(seed=1_000_000_000)",
        "done = False",
        "while not done:",
        "    obs, reward, terminated, truncated, info = env.step(policy.act(obs))",
        "    done = terminated or truncated",
        "```",
        "",
        f"or from the shell: `pixelds eval {f.repo_id} --episodes 100` (held-out seeds, expert and random "
        "policy for reference); a recipe starts from it with `init: " + f.repo_id + "`.",
        "",
        "With LeRobot:",
        "",
        LEROBOT_NOTES,
        "",
        "## Files",
        "",
        "`config.json` (LeRobot policy config of type `pixelds`, which is also the pixelds network config), "
        "`model.safetensors`, `train_config.yaml`, `eval_info.json` (every test episode)"
        + (", `metrics.csv`" if f.has_metrics else "")
        + (f", `{curve}`" if curve else "")
        + ".",
        "",
    ]
    return "\n".join(lines)


def dataset_facts(train_config: dict[str, Any]) -> list[dict]:
    """Each dataset of the run: its path, and where the folder is on this machine its size and content
    digest. Whether a path was a Hub id is not recorded in a run, so only ``--dataset`` says so."""
    import json

    out = []
    for d in train_config.get("datasets") or []:
        path = str(d.get("path", ""))
        entry: dict[str, Any] = {"path": path, "repo_id": None, "hub": False, "digest": None,
                                 "episodes": None, "max_episodes": d.get("max_episodes"),
                                 "split": d.get("split", "train")}  # fmt: skip
        meta_file = Path(path) / "meta" / "pixelds.json"
        if meta_file.is_file():
            meta = json.loads(meta_file.read_text())
            entry["digest"] = (meta.get("digest") or {}).get("value")
            entry["episodes"] = (meta.get("counts") or {}).get("episodes")
        out.append(entry)
    return out


def load_yaml(path: Path) -> dict:
    return yaml.safe_load(path.read_text()) or {}
