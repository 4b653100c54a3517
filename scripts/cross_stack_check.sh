#!/usr/bin/env bash
# Cross-stack check: a dataset written on one stack (Python 3.11 + lerobot 0.4.4 in .venv, or Python 3.12 +
# lerobot 0.7.1 in .venv312) validates on the other, and both stacks write the same episodes (the same
# per-episode content digests, in meta/pixelds.json and recomputed from the data by `pixelds validate`).
# Last, each dataset is extended (--resume with more episodes) on the other stack and validated on both.
#   bash scripts/cross_stack_check.sh            # needs .venv (quickstart.sh) and .venv312 (setup_py312.sh)
#   VENV_A=.venv VENV_B=.venv312-061 bash scripts/cross_stack_check.sh
# Small on purpose (6 + 2 episodes of block_stacking, 3 cubes): about 2 minutes on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."

A=${VENV_A:-.venv}
B=${VENV_B:-.venv312}
for v in "$A" "$B"; do
  [ -x "$v/bin/pixelds" ] || { echo "no $v/bin/pixelds: run scripts/quickstart.sh --install / scripts/setup_py312.sh" >&2; exit 2; }
done
work=$(mktemp -d "${TMPDIR:-/tmp}/pixelds-cross-XXXXXX")
trap 'rm -rf "$work"' EXIT
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}

stack() { "$1/bin/python" -c 'from pixelds.data import lerobot_compat as c; import sys; print(f"Python {sys.version.split()[0]}, {c.describe()}")'; }
gen=(generate --task block_stacking --config num_cubes=3 --seed-start 700 --commit-every 3 --workers 1 --quiet)

for v in "$A" "$B"; do
  echo "== $v ($(stack "$v")): writing 6 episodes"
  "$v/bin/pixelds" "${gen[@]}" --episodes 6 --out "$work/$(basename "$v")"
done
da=$work/$(basename "$A")
db=$work/$(basename "$B")

fail=0
for pair in "$A:$db" "$B:$da"; do
  v=${pair%%:*} dir=${pair#*:}
  echo "== validating $(basename "$dir") (written by the other stack) with $v"
  "$v/bin/pixelds" validate "$dir" || fail=1
done

echo "== per-episode digests, written by each stack"
"$A/bin/python" - "$da" "$db" <<'EOF' || fail=1
import json, sys
a, b = (json.load(open(f"{d}/meta/pixelds.json")) for d in sys.argv[1:3])
da, db = a["digest"]["episodes"], b["digest"]["episodes"]
same = sum(x == y for x, y in zip(da, db))
print(f"{len(da)} and {len(db)} episodes; {same} digests equal; dataset digest "
      f"{a['digest']['value'][:16]} vs {b['digest']['value'][:16]}")
print(f"lerobot_version recorded: {a.get('lerobot_version')} vs {b.get('lerobot_version')}")
sys.exit(0 if da == db and a["digest"]["value"] == b["digest"]["value"] else 1)
EOF

# Extending a dataset merges its episodes with new shards written by the other stack.
for pair in "$B:$da" "$A:$db"; do
  v=${pair%%:*} dir=${pair#*:}
  echo "== extending $(basename "$dir") by 2 episodes with $v, then validating on both stacks"
  "$v/bin/pixelds" "${gen[@]}" --episodes 8 --out "$dir" --resume || fail=1
  for w in "$A" "$B"; do
    log=$work/extend-$(basename "$dir")-$(basename "$w").txt
    "$w/bin/pixelds" validate "$dir" >"$log" 2>&1 || { cat "$log"; fail=1; }
    echo "   $w: $(tail -1 "$log")"
  done
done

[ "$fail" = 0 ] && echo "cross-stack check: PASS" || echo "cross-stack check: FAIL"
exit "$fail"
