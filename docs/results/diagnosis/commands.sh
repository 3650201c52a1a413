# The commands that made the files of this folder (docs/diagnosis.md), from the repository root.
# Calibrations use the force contact model, the default since the tenth session (`--contact vertical` gives the files of commit 311ca01). The lifted regime judged less any force at the grip point (`--lifted force`, the default until the twenty-second session; the default since, `weight-if-stopped`, and `weight`: lifted/).
# The calibrations (with the lifted regime) and the trade-off were made at 8705e0a, the four bench files at ab55e4d (letting go, docs/diagnosis.md §2; the calibrations made again there came out the same to the digit; the bench files before it, at d7a9c70, differ only in the learned policies' encoder cells, one episode of two centralized cells and severity errors in the fifth digit), from the checkout of that commit with its venv: PYTHONPATH=<worktree> .venv/bin/modbot diagnose ... (the lines below); The trace screenshot was made again at 4d0a640 with the calibration of this folder (Debian's chromium: apt-get install chromium). The 1000 more nominal episodes: nominal-1000/commands.sh; 3000: nominal-3000/commands.sh. The 200 more nominal episodes of §3: modbot diagnose bench RUN --calibration CAL --faults payload --episodes 200 --seed 20000.
set -e
cd "$(dirname "${BASH_SOURCE[0]}")/../../.."
D=docs/results/diagnosis
M="tools/venv.sh modbot"
$M diagnose calibrate --policy scripted --episodes 50 --lifted force --out $D/calibration-scripted-learn.json > /dev/null
$M diagnose bench --policy scripted --calibration $D/calibration-scripted-learn.json --episodes 50 --out $D/bench-scripted.json > $D/bench-scripted.txt &
$M diagnose calibrate modbot/examples/grasp-two-sac --episodes 50 --lifted force --out $D/calibration-grasp-two-sac.json > /dev/null
$M diagnose bench modbot/examples/grasp-two-sac --calibration $D/calibration-grasp-two-sac.json --episodes 50 --out $D/bench-grasp-two-sac.json > $D/bench-grasp-two-sac.txt
wait
$M diagnose calibrate modbot/examples/grasp-centralized-sac --episodes 50 --lifted force --out $D/calibration-grasp-centralized-sac.json > /dev/null
$M diagnose bench modbot/examples/grasp-centralized-sac --calibration $D/calibration-grasp-centralized-sac.json --episodes 50 --out $D/bench-grasp-centralized-sac.json > $D/bench-grasp-centralized-sac.txt &
$M diagnose bench --policy scripted --calibration $D/calibration-scripted-learn.json --episodes 50 --lasting --out $D/bench-scripted-lasting.json > $D/bench-scripted-lasting.txt
wait
$M diagnose tradeoff --policy scripted --calibration $D/calibration-scripted-learn.json --episodes 20 --out $D > $D/tradeoff-scripted.txt
# The trace screenshot of docs/diagnosis.md (needs Chromium: apt-get install chromium)
$M record --policy scripted --config learn --faults weak-elbow-mid --calibration $D/calibration-scripted-learn.json --seed 0 --out runs/diagnosis/weak-elbow-mid.rrd > /dev/null
tools/venv.sh python tools/trace_screenshot.py runs/diagnosis/weak-elbow-mid.rrd --out docs/images/diagnosis-trace.png --wait 60
echo ALLDONE
