# False alarms over 1000 more nominal episodes (seeds 30000+) per policy (docs/diagnosis.md §3,
# "False alarms over 1000 nominal episodes"). Made at d7a9c70 (the same to the episode at
# 8ae5fff) from its worktree and venv (PYTHONPATH=<worktree> .venv/bin/modbot ...; the .txt
# rendered from the .json by 23d0b5d's format_bench, which lists the alarmed episodes);
# the learned policies' files with their
# per-episode records (which episodes alarmed, when, as what, and whether the episode
# succeeded), the expert's without (it raised none). From the repository root:
set -e
cd "$(dirname "${BASH_SOURCE[0]}")/../../../.."
D=docs/results/diagnosis
O=$D/nominal-1000
M="tools/venv.sh modbot"
$M diagnose bench modbot/examples/grasp-two-sac --calibration $D/calibration-grasp-two-sac.json --nominal-only --episodes 1000 --seed 30000 --per-episode --out $O/two-sac.json > $O/two-sac.txt
$M diagnose bench modbot/examples/grasp-centralized-sac --calibration $D/calibration-grasp-centralized-sac.json --nominal-only --episodes 1000 --seed 30000 --per-episode --out $O/centralized.json > $O/centralized.txt
$M diagnose bench --policy scripted --calibration $D/calibration-scripted-learn.json --nominal-only --episodes 1000 --seed 30000 --out $O/scripted.json > $O/scripted.txt
