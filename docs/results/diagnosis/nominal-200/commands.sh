# Nominal false alarms over 200 more episodes (seeds 20000+) per policy (docs/diagnosis.md §3,
# "The lifted regime, measured"): the nominal cell of each file is the figure (its payload cell
# rides along). Made at 8705e0a + the next commit's text format, from the repository root:
set -e
cd "$(dirname "${BASH_SOURCE[0]}")/../../../.."
D=docs/results/diagnosis
O=$D/nominal-200
M="tools/venv.sh modbot"
$M diagnose bench modbot/examples/grasp-two-sac --calibration $D/calibration-grasp-two-sac.json --faults payload --episodes 200 --seed 20000 --out $O/two-sac.json > $O/two-sac.txt
$M diagnose bench modbot/examples/grasp-centralized-sac --calibration $D/calibration-grasp-centralized-sac.json --faults payload --episodes 200 --seed 20000 --out $O/centralized.json > $O/centralized.txt
$M diagnose bench --policy scripted --calibration $D/calibration-scripted-learn.json --faults payload --episodes 200 --seed 20000 --out $O/scripted.json > $O/scripted.txt
# before/: the same two learned-policy lines with the calibrations from before the lifted regime
# (git show 4b7151a:docs/results/diagnosis/calibration-grasp-two-sac.json, and the centralized one).
