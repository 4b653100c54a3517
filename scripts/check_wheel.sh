#!/usr/bin/env bash
# The package outside its checkout: build the wheel, install it into a temporary folder (only pixelds
# itself; its dependencies come from .venv), and from another folder list the packaged recipes, make a
# small dataset, render its card, run a few updates of the packaged quickstart recipe, stage its policy
# card, view an episode with the policy's Q maps, act with the trained policy, and run LeRobot's own
# commands on it through the plugin wheel (discovery, lerobot-eval beside pixelds eval, lerobot-train).
#   bash scripts/check_wheel.sh
set -euo pipefail
cd "$(dirname "$0")/.."
PY="$PWD/.venv/bin/python"
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
t0=$(date +%s)
rm -rf build  # a stale build/lib would put moved or deleted modules into the wheel
"$PY" -m pip wheel --quiet --no-deps -w "$T/dist" . ./plugins/lerobot_policy_pixelds >/dev/null
"$PY" -m pip install --quiet --no-deps --target "$T/site" "$T"/dist/pixelds-*.whl "$T"/dist/lerobot_policy_pixelds-*.whl
REPO=$PWD
cd "$T"
export PYTHONPATH="$T/site"  # the installed wheel, ahead of the checkout's editable install
pixelds() { "$PY" -m pixelds.cli.main "$@"; }
"$PY" -c "import pixelds, sys; sys.exit(0 if pixelds.__file__.startswith('$T/site') else 'not the wheel: ' + pixelds.__file__)"
recipes=$(pixelds recipes)
grep -q '^quickstart ' <<<"$recipes"
pixelds generate --task block_stacking --episodes 2 --workers 1 --out ds
pixelds card ds
test -s ds/README.md && test -s ds/preview.png
pixelds train quickstart "datasets=[{path: ds}]" pretrain.updates=3 online.episodes=0 eval.every=0 \
    eval.final_episodes=2 --out run --quiet
test -s run/eval_info.json
pixelds view ds --episode 1 --policy run --out view.html
grep -q 'policy Q' view.html
card=$(pixelds push run --repo-id local/quickstart-check --dry-run)
grep -q 'model-index' <<<"$card"
"$PY" -c "
import pixelds
p = pixelds.load_policy('run')
obs, _ = p.make_env().reset(seed=1_000_000_000)
print('installed policy acts:', p.act(obs))"
"$PY" "$REPO/scripts/check/lerobot_end_to_end.py" --policy run --task block_stacking --episodes 2 --batch 2 \
    --train-dataset ds --train-steps 2
echo "== wheel check passed in $(( $(date +%s) - t0 )) s (installed at $T/site, run from $T)"
