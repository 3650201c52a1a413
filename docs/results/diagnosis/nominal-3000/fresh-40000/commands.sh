# 3000 fresh nominal episodes (seeds 40000-42999) per learned policy, to confirm on seeds no
# choice was made on what the parent folder's seeds 30000-32999 chose (docs/diagnosis.md §3,
# "False alarms over 3000 nominal episodes, and letting go"): the default calibrations of
# docs/results/diagnosis/, and the centralized policy's force-torsion calibration on 200
# episodes (seeds 10000-10199) with its 50-episode grid. Made at ab55e4d from its worktree and
# venv (PYTHONPATH=<worktree> .venv/bin/modbot ...). From the repository root:
set -e
cd "$(dirname "${BASH_SOURCE[0]}")/../../../../.."
D=docs/results/diagnosis
O=$D/nominal-3000/fresh-40000
M="tools/venv.sh modbot"
$M diagnose calibrate modbot/examples/grasp-centralized-sac --episodes 200 --contact force-torsion --lifted force --out $O/calibration-grasp-centralized-sac-force-torsion-200.json > /dev/null
$M diagnose bench modbot/examples/grasp-centralized-sac --calibration $O/calibration-grasp-centralized-sac-force-torsion-200.json --nominal-only --episodes 3000 --seed 40000 --per-episode --out $O/centralized-force-torsion-200.json > $O/centralized-force-torsion-200.txt
$M diagnose bench modbot/examples/grasp-two-sac --calibration $D/calibration-grasp-two-sac.json --nominal-only --episodes 3000 --seed 40000 --per-episode --out $O/two-sac.json > $O/two-sac.txt
$M diagnose bench modbot/examples/grasp-centralized-sac --calibration $D/calibration-grasp-centralized-sac.json --nominal-only --episodes 3000 --seed 40000 --per-episode --out $O/centralized.json > $O/centralized.txt
$M diagnose bench modbot/examples/grasp-centralized-sac --calibration $O/calibration-grasp-centralized-sac-force-torsion-200.json --episodes 50 --out $O/bench-grasp-centralized-sac-force-torsion-200.json > $O/bench-grasp-centralized-sac-force-torsion-200.txt
