#!/usr/bin/env bash
# Regenerate the tables and plots of docs/results.md from the run folders of the session that
# trained them (runs/ is not committed: rerun the training commands in docs/results.md first).
#
#   tools/make_results.sh
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
R=docs/results
mkdir -p "$R"
M="tools/venv.sh modbot"
P="tools/venv.sh python"

# 1. The paper's headline: decentralized single SAC (split heads) vs centralized SAC.
$M plot runs/first-result/split-sac-seed0 runs/first-result/centralized-sac-seed0 \
  --out "$R/first-result.png" --title "split-sac vs centralized-sac, identical hyper-parameters"
$P tools/report_runs.py runs/first-result/split-sac-seed0 runs/first-result/centralized-sac-seed0 \
  --episodes 20 > "$R/first-result.md"

# 2. The reach learning check: two SAC agents vs one.
$M plot runs/reach-base/reach-two-sac-seed0 runs/reach-base/reach-centralized-sac-seed0 \
  --out "$R/reach.png" --title "reach: two SAC agents vs one"
$P tools/report_runs.py runs/reach-base/reach-two-sac-seed0 runs/reach-base/reach-centralized-sac-seed0 \
  --episodes 50 > "$R/reach.md"

# 3. The default fault sweep: grasp-and-lift (scripted expert and the two SAC runs) and reach.
$M faults sweep runs/first-result/centralized-sac-seed0 runs/first-result/split-sac-seed0 \
  --policy scripted --workers 2 --out "$R/sweep-grasp"
$M faults sweep runs/reach-base/reach-centralized-sac-seed0 modbot/examples/reach-two-sac \
  --workers 2 --out "$R/sweep-reach"

# 4. Re-adaptation of the shipped two-agent reach policy: affected agent only vs all agents.
for fault in weak-joint3 swapped-wrist; do
  $M plot runs/adapt/$fault-affected runs/adapt/$fault-all --out "$R/adapt-$fault.png" \
    --title "adaptation under $fault: affected agent only vs all agents"
  $P tools/report_adaptation.py runs/adapt/$fault-affected runs/adapt/$fault-all > "$R/adapt-$fault.md"
done
