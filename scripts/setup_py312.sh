#!/usr/bin/env bash
# Second install path: Python >= 3.12 with the newer lerobot (0.7.1 by default, or LEROBOT_VERSION=0.6.1)
# and the huggingface-hub it needs, in its own virtual environment (.venv312, or VENV=...). The default
# install (scripts/quickstart.sh: Python 3.11, lerobot 0.4.4, .venv) is not touched.
#   bash scripts/setup_py312.sh                        # lerobot 0.7.1 into .venv312
#   LEROBOT_VERSION=0.6.1 VENV=.venv312-061 bash scripts/setup_py312.sh
#   PYTHON312=/path/to/python3.12 bash scripts/setup_py312.sh
#
# pybullet 3.2.7 ships no wheel for Python 3.12, so pip builds it from source: this needs a C++ compiler
# (g++) and takes about 17 CPU minutes the first time; pip caches the built wheel, so later installs reuse
# it. torch comes from the PyTorch CPU wheel index when that is reachable, otherwise from PyPI.
set -euo pipefail
cd "$(dirname "$0")/.."

LEROBOT_VERSION=${LEROBOT_VERSION:-0.7.1}
VENV=${VENV:-.venv312}

PY=${PYTHON312:-}
if [ -z "$PY" ]; then
  for cand in python3.12 python3.13 "$(pyenv root 2>/dev/null)/versions/3.12"*/bin/python3.12; do
    # (a pyenv shim exists but fails when that version is not selected, so try running it)
    if "$cand" -c 'import sys; sys.exit(sys.version_info < (3, 12))' >/dev/null 2>&1; then PY=$cand; break; fi
  done
fi
[ -n "$PY" ] || { echo "no Python >= 3.12 found; set PYTHON312=/path/to/python3.12" >&2; exit 1; }
"$PY" -c 'import sys; sys.exit(0 if sys.version_info >= (3, 12) else "this install path needs Python >= 3.12")'
command -v g++ >/dev/null 2>&1 || { echo "g++ is needed to build pybullet from source (apt-get install g++)" >&2; exit 1; }

if [ ! -x "$VENV/bin/python" ]; then
  echo "== creating $VENV with $("$PY" --version)"
  "$PY" -m venv "$VENV"
fi
pip=("$VENV/bin/python" -m pip)
"${pip[@]}" install --quiet --upgrade pip

want="lerobot[dataset,training]==$LEROBOT_VERSION $(cat pyproject.toml plugins/lerobot_policy_pixelds/pyproject.toml | sha256sum | cut -c1-16)"
stamp=$VENV/.pixelds-installed
if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
  echo "== $VENV is up to date ($want)"
  exit 0
fi

# torch first, pinned to the version pyproject.toml names, from the CPU index when it answers.
torch_pin=$(grep -o '"torch==[^"]*"' pyproject.toml | tr -d '"')
vision_pin=$(grep -o '"torchvision==[^"]*"' pyproject.toml | tr -d '"')
cpu_index=https://download.pytorch.org/whl/cpu
if "$VENV/bin/python" -c "import urllib.request as u; u.urlopen('$cpu_index/torch/', timeout=10)" 2>/dev/null; then
  echo "== installing $torch_pin $vision_pin (CPU build)"
  "${pip[@]}" install --quiet "$torch_pin" "$vision_pin" --index-url "$cpu_index"
else
  echo "== installing $torch_pin $vision_pin from PyPI (the CPU wheel index is not reachable)"
  "${pip[@]}" install --quiet "$torch_pin" "$vision_pin"
fi

echo "== building pybullet from source if pip has no cached wheel (g++, ~17 CPU minutes the first time)"
"${pip[@]}" install --quiet "$(grep -o '"pybullet==[^"]*"' pyproject.toml | tr -d '"')"

echo "== installing pixelds (editable) with lerobot[dataset,training]==$LEROBOT_VERSION (training: lerobot-train needs accelerate)"
"${pip[@]}" install --quiet -e '.[dev]' "lerobot[dataset,training]==$LEROBOT_VERSION"
# LeRobot's commands find the pixelds policy and env types through this plugin distribution.
"${pip[@]}" install --quiet --no-deps -e ./plugins/lerobot_policy_pixelds
"$VENV/bin/python" - <<'EOF'
import huggingface_hub, lerobot, sys
from pixelds.data import lerobot_compat as c
print(f"== {sys.version.split()[0]}: lerobot {lerobot.__version__}, huggingface-hub "
      f"{huggingface_hub.__version__}, pixelds compat layer: {c.LEROBOT_API}")
EOF
echo "$want" >"$stamp"
