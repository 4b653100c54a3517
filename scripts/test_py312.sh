#!/usr/bin/env bash
# The dataset, buffer, hub and LeRobot-plugin tests on the Python >= 3.12 stack (.venv312 from
# scripts/setup_py312.sh, or VENV=...), LeRobot's own commands on a small run (discovery, lerobot-eval
# beside pixelds eval, lerobot-train), then the cross-stack check when the default .venv exists too.
#   bash scripts/test_py312.sh            # tests + cross-stack check
#   bash scripts/test_py312.sh --tests    # tests only
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${VENV:-.venv312}
[ -x "$VENV/bin/python" ] || { echo "no $VENV: run scripts/setup_py312.sh first" >&2; exit 2; }
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}
"$VENV/bin/python" -c 'import sys; from pixelds.data import lerobot_compat as c; print(f"== Python {sys.version.split()[0]}, {c.describe()}")'
"$VENV/bin/python" -m pytest -q -p no:cacheprovider tests/test_data_generate.py tests/test_data_schema.py tests/test_data_validate.py tests/test_data_hdf5.py \
  tests/test_data_card.py tests/test_buffer.py tests/test_data_hub.py tests/test_policies.py tests/test_view.py \
  tests/test_lerobot_plugin.py
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
"$VENV/bin/pixelds" generate --task block_stacking --episodes 2 --workers 1 --out "$T/ds" >/dev/null
"$VENV/bin/pixelds" train quickstart "datasets=[{path: $T/ds}]" pretrain.updates=3 online.episodes=0 eval.every=0 \
  eval.final_episodes=2 --out "$T/run" --quiet
"$VENV/bin/python" scripts/check/lerobot_end_to_end.py --policy "$T/run" --task block_stacking --episodes 2 --batch 2 \
  --train-dataset "$T/ds" --train-steps 2
if [ "${1:-}" != "--tests" ] && [ -x .venv/bin/pixelds ]; then
  VENV_B=$VENV bash scripts/cross_stack_check.sh
fi
