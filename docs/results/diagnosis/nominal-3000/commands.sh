# False alarms over 3000 more nominal episodes (seeds 30000-32999) per learned policy, and 1000
# of the scripted expert (docs/diagnosis.md §3, "False alarms over 3000 nominal episodes, and
# letting go"). Made at ab55e4d (letting go, §2) from its worktree and venv
# (PYTHONPATH=<worktree> .venv/bin/modbot ...), with the calibrations of the parent folder
# (the same to the digit when made again at ab55e4d) and force-torsion/'s for the centralized
# policy's second line; the learned policies' files with their per-episode records. The
# seeds 30000-30999 are nominal-1000/'s. From the repository root:
set -e
cd "$(dirname "${BASH_SOURCE[0]}")/../../../.."
D=docs/results/diagnosis
O=$D/nominal-3000
M="tools/venv.sh modbot"
$M diagnose bench modbot/examples/grasp-two-sac --calibration $D/calibration-grasp-two-sac.json --nominal-only --episodes 3000 --seed 30000 --per-episode --out $O/two-sac.json > $O/two-sac.txt
$M diagnose bench modbot/examples/grasp-centralized-sac --calibration $D/calibration-grasp-centralized-sac.json --nominal-only --episodes 3000 --seed 30000 --per-episode --out $O/centralized.json > $O/centralized.txt
$M diagnose bench modbot/examples/grasp-centralized-sac --calibration $D/force-torsion/calibration-grasp-centralized-sac.json --nominal-only --episodes 3000 --seed 30000 --per-episode --out $O/centralized-force-torsion.json > $O/centralized-force-torsion.txt
$M diagnose bench --policy scripted --calibration $D/calibration-scripted-learn.json --nominal-only --episodes 1000 --seed 30000 --out $O/scripted.json > $O/scripted.txt
