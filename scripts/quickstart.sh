#!/usr/bin/env bash
# Quickstart: create (or reuse) .venv, install pixelds with its pinned dependencies, run the main job.
#   bash scripts/quickstart.sh            # install + main job
#   bash scripts/quickstart.sh --install  # install only
set -euo pipefail
cd "$(dirname "$0")/.."

PY=${PYTHON:-python3.11}
command -v "$PY" >/dev/null 2>&1 || PY=python3
"$PY" -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else "pixelds needs Python >= 3.11")'

if [ ! -x .venv/bin/python ]; then
  echo "== creating .venv with $("$PY" --version)"
  "$PY" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' ||
    echo "== note: not 3.11: this installs the lerobot 0.6/0.7 stack and builds pybullet (needs g++), see docs/python312.md; PYTHON=python3.11 picks the tested one"
  "$PY" -m venv .venv
fi
# Reinstall only when pyproject.toml changed (the install is editable, so code changes need none) (the first install is ~3 minutes and ~9 GB).
stamp=.venv/.pixelds-installed
# pixelds, then the small plugin distribution through which LeRobot's commands (lerobot-train,
# lerobot-eval) find the pixelds policy and env types.
if [ ! -f "$stamp" ] || ! cat pyproject.toml plugins/lerobot_policy_pixelds/pyproject.toml | cmp -s - "$stamp"; then
  echo "== installing pixelds and its pinned dependencies into .venv"
  .venv/bin/python -m pip install --quiet --upgrade pip
  .venv/bin/python -m pip install --quiet -e '.[dev]'
  .venv/bin/python -m pip install --quiet --no-deps -e ./plugins/lerobot_policy_pixelds
  cat pyproject.toml plugins/lerobot_policy_pixelds/pyproject.toml >"$stamp"
fi

[ "${1:-}" = "--install" ] && exit 0

mkdir -p outputs
echo "== main job (recipes/quickstart.yaml): 50 expert episodes -> LeRobot dataset, pretrain, fine-tune, evaluate"
.venv/bin/pixelds train recipes/quickstart.yaml --out runs/quickstart --resume
.venv/bin/pixelds plot runs/quickstart --out outputs/quickstart_curve.png
.venv/bin/pixelds render --task block_stacking --seed 1000000000 --out outputs/quickstart_expert.png
