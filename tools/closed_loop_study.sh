#!/usr/bin/env bash
# The closed loop measured (docs/diagnosis.md §5): for 3 parent seeds each of the two-agent and
# the centralized grasp-and-lift policies (the reproduction study's final policies), adapt each
# under weak-joint3 and weak-joint5 (10 K steps, fresh buffers with the parent's nominal
# demonstrations), build one policy library, calibrate the diagnosis on each parent, then
# evaluate every parent under each fault from the start and from step 50 with --respond none,
# oracle and diagnosed on the same 50 seeded episodes. Two jobs at a time (one per core).
#
#   tools/closed_loop_study.sh runs/closed-loop        # then:
#   tools/venv.sh python tools/closed_loop_report.py runs/closed-loop --out docs/results/closed-loop
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
out="$(realpath -m "${1:-runs/closed-loop}")"
steps="${STEPS:-10000}"
episodes="${EPISODES:-50}"
modbot=("$root/tools/venv.sh" modbot)
policies="$root/docs/results/studies/reproduce-learn/policies"
parents=()
for exp in grasp-two-sac grasp-centralized-sac; do
  for seed in 0 1 2; do parents+=("$exp/seed$seed"); done
done
mkdir -p "$out/adapt" "$out/calibration" "$out/evaluate"
jobs=()
for p in "${parents[@]}"; do
  for fault in weak-joint3 weak-joint5; do
    dir="$out/adapt/${p//\//-}-$fault"
    [[ -f "$dir/done" ]] && continue
    jobs+=("rm -rf '$dir' && OMP_NUM_THREADS=1 nice ${modbot[*]} adapt '$policies/$p' --faults $fault --steps $steps --replay fresh --demonstrations nominal --evaluate-every $((steps / 2)) --eval-episodes 20 --out '$dir' --json > '$dir.json' && touch '$dir/done'")
  done
  cal="$out/calibration/${p//\//-}.json"
  [[ -f "$cal" ]] || jobs+=("OMP_NUM_THREADS=1 nice ${modbot[*]} diagnose calibrate '$policies/$p' --episodes $episodes --out '$cal' --json > /dev/null")
done
printf '%s\n' "${jobs[@]}" | xargs -P 2 -I{} bash -c {}
"${modbot[@]}" diagnose library "$out"/adapt/*/ --out "$out/library.json" > /dev/null
jobs=()
for p in "${parents[@]}"; do
  for fault in weak-joint3 weak-joint5 weak-joint3-mid weak-joint5-mid; do
    for respond in none oracle diagnosed; do
      file="$out/evaluate/${p//\//-}-$fault-$respond.json"
      [[ -f "$file" ]] && continue
      jobs+=("OMP_NUM_THREADS=1 nice ${modbot[*]} evaluate '$policies/$p' --faults $fault --respond $respond --library '$out/library.json' --calibration '$out/calibration/${p//\//-}.json' --episodes $episodes --json > '$file.tmp' && mv '$file.tmp' '$file'")
    done
  done
done
printf '%s\n' "${jobs[@]}" | xargs -P 2 -I{} bash -c {}
echo "closed-loop study done: $out"
