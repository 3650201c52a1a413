# The files of this folder (docs/diagnosis.md §3, "Stalls, measured"), from the repository root.
# *-stalls.json: each policy calibrated again with --stalls (thresholds equal to ../'s files, plus
# stall_steps); bench-*-10.json: the grid at 10 episodes per cell with ../'s calibrations (no stall
# record; made at 0c5ea68, which had no stall watch: the same as a file without stall_steps);
# bench-*-stalls-10.json: the same grid and episodes with the --stalls calibrations (at 9065d85).
# bench-*-stalls-50.json: the grid at 50 episodes per cell with the --stalls calibrations (at 06d47e2;
# compare with ../bench-*.json, the same grid without the stall record: rerun at 06d47e2 for
# grasp-two-sac, identical cell for cell).
set -e
cd "$(dirname "${BASH_SOURCE[0]}")/../../../.."
D=docs/results/diagnosis; S=$D/stalls; M="tools/venv.sh modbot"
$M diagnose calibrate --policy scripted --episodes 50 --stalls --lifted force --out $S/calibration-scripted-learn-stalls.json > /dev/null
for p in two-sac centralized-sac; do
  $M diagnose calibrate modbot/examples/grasp-$p --episodes 50 --stalls --lifted force --out $S/calibration-grasp-$p-stalls.json > /dev/null
done
$M diagnose bench --policy scripted --calibration $D/calibration-scripted-learn.json --episodes 10 --json --out $S/bench-scripted-10.json > /dev/null
$M diagnose bench --policy scripted --calibration $S/calibration-scripted-learn-stalls.json --episodes 10 --json --out $S/bench-scripted-stalls-10.json > /dev/null
for p in two-sac centralized-sac; do
  $M diagnose bench modbot/examples/grasp-$p --calibration $D/calibration-grasp-$p.json --episodes 10 --json --out $S/bench-grasp-$p-10.json > /dev/null
  $M diagnose bench modbot/examples/grasp-$p --calibration $S/calibration-grasp-$p-stalls.json --episodes 10 --json --out $S/bench-grasp-$p-stalls-10.json > /dev/null
done
$M diagnose bench --policy scripted --calibration $S/calibration-scripted-learn-stalls.json --episodes 50 --json --out $S/bench-scripted-stalls-50.json > /dev/null
for p in two-sac centralized-sac; do
  $M diagnose bench modbot/examples/grasp-$p --calibration $S/calibration-grasp-$p-stalls.json --episodes 50 --json --out $S/bench-grasp-$p-stalls-50.json > /dev/null
done
# bench-*-stalls-50-visible.json: the same grid, episodes and --stalls calibrations, rerun at the
# commit after 6cfed4d with the "visible" figure (the step from which the fault's torque alone
# would pass its joint's threshold); on another machine, the shared figures came out the same.
for p in two-sac centralized-sac; do
  $M diagnose bench modbot/examples/grasp-$p --calibration $S/calibration-grasp-$p-stalls.json --episodes 50 --json --out $S/bench-grasp-$p-stalls-50-visible.json > /dev/null
done
tools/venv.sh python tools/diagnosis_goal_cells.py $S/bench-grasp-*-stalls-50-visible.json > $S/goal-cells-visible.txt
