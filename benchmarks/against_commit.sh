#!/usr/bin/env bash
# Whole-process times of shipped scenes at an earlier commit and at the working tree, interleaved on the same
# machine in the same minutes, with the loop time and wave statistics of each run's summary.json.
#
#   bash benchmarks/against_commit.sh COMMIT SCENE [SCENE ...]
#   e.g. bash benchmarks/against_commit.sh 2b13db4^ beam2x2x30_single beam2x2x30_double   (before issue 14)
#   PICTURES="yes no" bash benchmarks/against_commit.sh ...   also runs each scene with --no-plots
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
  for side in old new; do
    dir=$([ "$side" = old ] && echo "$tmp/old" || echo "$root")
    t0=$(date +%s.%N)
    (cd "$dir" && "$py" -m tensfem --quiet run "$scene" --out "$tmp/$side-$scene-$pictures" $flag >/dev/null)
    t1=$(date +%s.%N)
    "$py" - "$tmp/$side-$scene-$pictures/summary.json" "$scene" "$([ "$side" = old ] && echo "$commit" || echo "working tree")" \
      "$t0" "$t1" "$pictures" <<'EOF'
import json, sys
d = json.load(open(sys.argv[1]))
keys = [k for k in d if k.startswith(("ccw_speed_mean", "ccw_energy_fraction_")) and isinstance(d[k], float)]
stats = ", ".join(f"{k} {d[k]:.4g}" for k in keys) + f", energy_drift {d['energy_drift']:.3g}"
wall = float(sys.argv[5]) - float(sys.argv[4])
print(f"| {sys.argv[2]} | {sys.argv[6]} | {sys.argv[3]} | {wall:.1f} | {d['wall_s']:.1f} | {d['n_steps']} | {stats} |")
EOF
  done
 done
done
