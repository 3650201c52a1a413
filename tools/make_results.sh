#!/usr/bin/env bash
# Regenerate the tables and plots of docs/results.md from the run folders of the sessions that
# trained them (runs/ is not committed: rerun the training commands in docs/results.md first).
#
#   tools/make_results.sh
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
R=docs/results
mkdir -p "$R"
M="tools/venv.sh modbot"
P="tools/venv.sh python"

# 1. The paper's headline: decentralized single SAC (split heads) vs centralized SAC, 2 seeds.
FIRST=(runs/first-result/split-sac-seed0 runs/first-result/split-sac-seed1
       runs/first-result/centralized-sac-seed0 runs/first-result/centralized-sac-seed1)
$M plot "${FIRST[@]}" --out "$R/first-result.png" \
  --title "split-sac vs centralized-sac, identical hyper-parameters (thin: each seed)"
$P tools/report_runs.py "${FIRST[@]}" --episodes 20 > "$R/first-result.md"

# 2. The reach learning check: two SAC agents vs one, 3 seeds each.
REACH=(runs/reach-base/reach-two-sac-seed{0,1,2} runs/reach-base/reach-centralized-sac-seed{0,1,2})
$M plot "${REACH[@]}" --out "$R/reach.png" --title "reach: two SAC agents vs one"
$P tools/report_runs.py "${REACH[@]}" --episodes 50 > "$R/reach.md"

# 3. The default fault sweep: grasp-and-lift (scripted expert and the two seed-0 SAC runs) and
#    reach (3 seeds of each policy, pooled per experiment).
$M faults sweep runs/first-result/centralized-sac-seed0 runs/first-result/split-sac-seed0 \
  --policy scripted --workers 2 --out "$R/sweep-grasp"
$M faults sweep "${REACH[@]}" --workers 2 --out "$R/sweep-reach"

# 4. Re-adaptation of the two-agent reach policy (seed 0: the shipped one; seeds 1 and 2:
#    runs/reach-base), affected agent only vs all agents, pooled over the 3 seeds.
for fault in weak-joint3 swapped-wrist; do
  ADAPT=(runs/adapt/$fault-affected runs/adapt/$fault-affected-seed{1,2}
         runs/adapt/$fault-all runs/adapt/$fault-all-seed{1,2})
  $M plot "${ADAPT[@]}" --out "$R/adapt-$fault.png" \
    --title "adaptation under $fault: affected agent only vs all agents (3 seeds)"
  $P tools/report_adaptation.py "${ADAPT[@]}" > "$R/adapt-$fault.md"
done
