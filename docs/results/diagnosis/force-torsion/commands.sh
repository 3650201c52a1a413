# The force-torsion contact model against the default force model (docs/diagnosis.md §3, "The
# torsion contact model, measured"): calibrations on the same 50 nominal episodes as the
# parent folder's, 1000 more nominal episodes per policy and the benchmark grid on the same
# seeds. Made at c9c8fa7 from its worktree and venv (PYTHONPATH=<worktree> .venv/bin/modbot).
# Compare with ../bench-*.json and ../nominal-1000/ (tools/bench_compare.py OLD NEW).
# From the repository root:
set -e
cd "$(dirname "${BASH_SOURCE[0]}")/../../../.."
O=docs/results/diagnosis/force-torsion
M="tools/venv.sh modbot"
for p in grasp-centralized-sac grasp-two-sac; do
  $M diagnose calibrate modbot/examples/$p --episodes 50 --contact force-torsion --lifted force --out $O/calibration-$p.json > /dev/null
done
$M diagnose calibrate --policy scripted --episodes 50 --contact force-torsion --lifted force --out $O/calibration-scripted-learn.json > /dev/null
$M diagnose bench modbot/examples/grasp-centralized-sac --calibration $O/calibration-grasp-centralized-sac.json --nominal-only --episodes 1000 --seed 30000 --per-episode --out $O/nominal-1000-centralized.json > $O/nominal-1000-centralized.txt
$M diagnose bench modbot/examples/grasp-two-sac --calibration $O/calibration-grasp-two-sac.json --nominal-only --episodes 1000 --seed 30000 --per-episode --out $O/nominal-1000-two-sac.json > $O/nominal-1000-two-sac.txt
$M diagnose bench --policy scripted --calibration $O/calibration-scripted-learn.json --nominal-only --episodes 1000 --seed 30000 --out $O/nominal-1000-scripted.json > $O/nominal-1000-scripted.txt
for p in grasp-centralized-sac grasp-two-sac; do
  $M diagnose bench modbot/examples/$p --calibration $O/calibration-$p.json --episodes 50 --out $O/bench-$p.json > $O/bench-$p.txt
done
$M diagnose bench --policy scripted --calibration $O/calibration-scripted-learn.json --episodes 50 --out $O/bench-scripted.json > $O/bench-scripted.txt
