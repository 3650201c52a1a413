# The main files' grid, episodes and calibrations (../calibration-grasp-*.json: the force contact
# model, no stall record, modbot diagnose calibrate's defaults), rerun with the "visible" figure
# (docs/diagnosis.md §3) at 082e4f4; the figures shared with ../bench-grasp-*.json came out the
# same. From the repository root.
set -e
cd "$(dirname "${BASH_SOURCE[0]}")/../../../.."
D=docs/results/diagnosis; V=$D/visible; M="tools/venv.sh modbot"
for p in two-sac centralized-sac; do
  $M diagnose bench modbot/examples/grasp-$p --calibration $D/calibration-grasp-$p.json --episodes 50 --json --out $V/bench-grasp-$p-visible.json > /dev/null
done
tools/venv.sh python tools/diagnosis_goal_cells.py $V/bench-grasp-*-visible.json > $V/goal-cells.txt
tools/venv.sh python tools/diagnosis_goal_cells.py --onset 0 $V/bench-grasp-*-visible.json >> $V/goal-cells.txt
