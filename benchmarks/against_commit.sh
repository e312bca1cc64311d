#!/usr/bin/env bash
# Whole-process times of shipped scenes at an earlier commit and at the working tree, interleaved on the same
# machine in the same minutes, with the loop time and wave statistics of each run's summary.json.
#
#   bash benchmarks/against_commit.sh COMMIT SCENE [SCENE ...]
#   e.g. bash benchmarks/against_commit.sh 2b13db4^ beam2x2x30_single beam2x2x30_double   (before issue 14)
#   PICTURES="yes no" bash benchmarks/against_commit.sh ...   also runs each scene with --no-plots
#   NEW_REPS=3 bash benchmarks/against_commit.sh ...           runs the working tree three times, once before the
#                                                               earlier commit's run and twice after it
#
# A short run can fall into a slow minute of this machine that a run ten times longer averages out; with NEW_REPS
# above 1 the last row of each scene gives the ratio of the earlier commit's time to the median of the working
# tree's runs.
#
# The earlier commit runs from a git worktree in a temporary folder with this checkout's .venv (its own numba
# cache is filled first by a short run of the first scene, so that no run pays a compilation). Outputs go to a
# temporary folder, which is removed at the end; the table goes to standard output.
set -euo pipefail
commit=${1:?usage: against_commit.sh COMMIT SCENE [SCENE ...]}
shift
[ $# -gt 0 ] || { echo "usage: against_commit.sh COMMIT SCENE [SCENE ...]" >&2; exit 2; }
root=$(git rev-parse --show-toplevel)
py="$root/.venv/bin/python"
tmp=$(mktemp -d)
trap 'git -C "$root" worktree remove --force "$tmp/old" >/dev/null 2>&1 || true; rm -rf "$tmp"' EXIT
git -C "$root" worktree add -q --detach "$tmp/old" "$commit"
sed -E 's/^t_end = [0-9.e+-]+/t_end = 0.002/' "$tmp/old/tensfem/scenes/$1.toml" > "$tmp/warm.toml"
(cd "$tmp/old" && "$py" -m tensfem --quiet run "$tmp/warm.toml" --out "$tmp/warm" --no-plots >/dev/null)
echo "| scene | pictures | code | whole process [s] | loop [s] | steps | summary: ccw speed, energy fractions, energy drift |"
echo "|---|---|---|---|---|---|---|"
for scene in "$@"; do
 for pictures in ${PICTURES:-yes}; do
  flag=$([ "$pictures" = no ] && echo "--no-plots" || true)
  runs="new old"
  for _ in $(seq 2 "${NEW_REPS:-1}"); do runs="$runs new"; done
  : > "$tmp/times-$scene-$pictures"
  k=0
  for side in $runs; do
    k=$((k + 1))
    dir=$([ "$side" = old ] && echo "$tmp/old" || echo "$root")
    t0=$(date +%s.%N)
    (cd "$dir" && "$py" -m tensfem --quiet run "$scene" --out "$tmp/$side-$scene-$pictures-$k" $flag >/dev/null)
    t1=$(date +%s.%N)
    "$py" - "$tmp/$side-$scene-$pictures-$k/summary.json" "$scene" "$([ "$side" = old ] && echo "$commit" || echo "working tree")" \
      "$t0" "$t1" "$pictures" "$side" "$tmp/times-$scene-$pictures" <<'EOF'
import json, sys
d = json.load(open(sys.argv[1]))
keys = [k for k in d if k.startswith(("ccw_speed_mean", "ccw_energy_fraction_")) and isinstance(d[k], float)]
stats = ", ".join(f"{k} {d[k]:.4g}" for k in keys) + f", energy_drift {d['energy_drift']:.3g}"
wall = float(sys.argv[5]) - float(sys.argv[4])
print(f"| {sys.argv[2]} | {sys.argv[6]} | {sys.argv[3]} | {wall:.1f} | {d['wall_s']:.1f} | {d['n_steps']} | {stats} |")
with open(sys.argv[8], "a") as fh:
    fh.write(f"{sys.argv[7]} {wall} {d['wall_s']}\n")
EOF
  done
  if [ "${NEW_REPS:-1}" -gt 1 ]; then
    "$py" - "$tmp/times-$scene-$pictures" "$scene" "$pictures" <<'EOF'
import statistics, sys
rows = [line.split() for line in open(sys.argv[1])]
old = [(float(w), float(l)) for side, w, l in rows if side == "old"][0]
new = [(float(w), float(l)) for side, w, l in rows if side == "new"]
w, l = statistics.median(x[0] for x in new), statistics.median(x[1] for x in new)
print(f"| {sys.argv[2]} | {sys.argv[3]} | earlier / median of the {len(new)} working-tree runs | ×{old[0] / w:.2f} "
      f"({old[0]:.1f} / {w:.1f}) | ×{old[1] / l:.2f} ({old[1]:.1f} / {l:.1f}) | | |")
EOF
  fi
 done
done
