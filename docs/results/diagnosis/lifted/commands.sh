# The commands that made the files of this folder (docs/diagnosis.md §2 and §3, "The lifted
# regime judged less the weight" and "The stop test widened"), from the repository root, in
# the twenty-second session (stops-widened/: the twenty-third, at the end of this file):
#   weight/             `--lifted weight` (7d6e3ee), run at ec5e532 from its worktree and venv
#                       (PYTHONPATH=<worktree> .venv/bin/modbot ...);
#   weight-if-stopped/  `--lifted weight-if-stopped` (the default since), run with the code
#                       of 46569a9 (a worktree of bc3aec1 with 46569a9's modbot/faults/stall.py,
#                       the same code) and its venv; its nominal records are nominal-3000/'s and
#                       nominal-3000/fresh-40000/'s JSON files, episode for episode (0101b3d's
#                       one-step stop test gave the same false alarms, and 97.9 / 90.9 % for
#                       98.1 / 91.1 % within 2 steps at step 50);
#   stop-rule/          the default calibrations of the parent folder with the stop rule
#                       (stall.stopped_dead, 7d6e3ee), at ec5e532: beside the parent folder's
#                       bench files (ab55e4d), the scripted expert's and the two-agent policy's
#                       the same to the digit, the centralized policy's but one episode.
# The nominal runs were made with --per-episode --out FILE.json; only their printed tables
# (.txt: the count, its Wilson interval and the alarmed seeds) are kept, for the repository's
# size: the same command writes the JSON again. The centralized policy's 3000 fresh episodes
# under force-torsion with `--lifted weight` ran as two halves of 1500 (seeds 40000 and 41500, the
# same episodes: weight/nominal-40000-centralized-force-torsion-200-{first,second}-half.txt).
set -e
cd "$(dirname "${BASH_SOURCE[0]}")/../../../.."
D=docs/results/diagnosis
M="tools/venv.sh modbot"
C2=modbot/examples/grasp-two-sac
CC=modbot/examples/grasp-centralized-sac
$M diagnose bench $CC --calibration $D/calibration-grasp-centralized-sac.json --episodes 50 --out $D/lifted/stop-rule/bench-grasp-centralized-sac.json > $D/lifted/stop-rule/bench-grasp-centralized-sac.txt
$M diagnose bench $C2 --calibration $D/calibration-grasp-two-sac.json --episodes 50 --out $D/lifted/stop-rule/bench-grasp-two-sac.json > $D/lifted/stop-rule/bench-grasp-two-sac.txt
$M diagnose bench --policy scripted --calibration $D/calibration-scripted-learn.json --episodes 50 --out $D/lifted/stop-rule/bench-scripted.json > $D/lifted/stop-rule/bench-scripted.txt
for L in weight weight-if-stopped; do
  O=$D/lifted/$L
  for P in two-sac centralized; do
    $M diagnose calibrate modbot/examples/grasp-$P-sac --episodes 50 --lifted $L --out $O/calibration-grasp-$P-sac.json > /dev/null
  done
  $M diagnose calibrate $CC --episodes 200 --contact force-torsion --lifted $L --out $O/calibration-grasp-centralized-sac-force-torsion-200.json > /dev/null
  $M diagnose calibrate --policy scripted --episodes 50 --lifted $L --out $O/calibration-scripted-learn.json > /dev/null
  for NS in grasp-two-sac:two-sac grasp-centralized-sac:centralized grasp-centralized-sac-force-torsion-200:centralized-force-torsion-200; do
    N=${NS%%:*}; S=${NS#*:}  # the calibration's and the nominal files' names
    RUN=$C2; [ $N != grasp-two-sac ] && RUN=$CC
    $M diagnose bench $RUN --calibration $O/calibration-$N.json --episodes 50 --out $O/bench-$N.json > $O/bench-$N.txt
    $M diagnose bench $RUN --calibration $O/calibration-$N.json --nominal-only --episodes 3000 --seed 30000 --per-episode --out /tmp/nominal.json > $O/nominal-30000-$S.txt
    $M diagnose bench $RUN --calibration $O/calibration-$N.json --nominal-only --episodes 3000 --seed 40000 --per-episode --out /tmp/nominal.json > $O/nominal-40000-$S.txt
  done
  $M diagnose bench --policy scripted --calibration $O/calibration-scripted-learn.json --episodes 50 --out $O/bench-scripted.json > $O/bench-scripted.txt
  $M diagnose bench --policy scripted --calibration $O/calibration-scripted-learn.json --nominal-only --episodes 1000 --seed 30000 --out /tmp/nominal.json > $O/nominal-30000-scripted.txt
done
# stops-widened/: the calibrations of weight-if-stopped/ with the widened stop test (twenty-third
# session, stall.RecentStops: 5 mrad/s of motion, a refused start, the count held through a
# resting reference), run at e03b6ab from its worktree and venv; the nominal records
# (--per-episode) were compared with nominal-3000/'s JSON files (seeds 30000+; fresh-40000/'s
# for 40000+): the same, episode for episode.
O=$D/lifted/stops-widened
W=$D/lifted/weight-if-stopped
for NS in grasp-two-sac:two-sac grasp-centralized-sac:centralized grasp-centralized-sac-force-torsion-200:centralized-force-torsion-200; do
  N=${NS%%:*}; S=${NS#*:}
  RUN=$C2; [ $N != grasp-two-sac ] && RUN=$CC
  $M diagnose bench $RUN --calibration $W/calibration-$N.json --episodes 50 --out $O/bench-$N.json > $O/bench-$N.txt
  for SEED in 30000 40000; do
    $M diagnose bench $RUN --calibration $W/calibration-$N.json --nominal-only --episodes 3000 --seed $SEED --per-episode --out /tmp/nominal.json > $O/nominal-$SEED-$S.txt
  done
done
$M diagnose bench --policy scripted --calibration $W/calibration-scripted-learn.json --episodes 50 --out $O/bench-scripted.json > $O/bench-scripted.txt
$M diagnose bench --policy scripted --calibration $W/calibration-scripted-learn.json --nominal-only --episodes 1000 --seed 30000 --out /tmp/nominal.json > $O/nominal-30000-scripted.txt
# margins/: the centralized policy calibrated under force-torsion on 200 episodes at lower
# threshold margins (the default 0.5 is stops-widened/'s), run at e03b6ab the same way.
for MARGIN in 0.25 0.1; do
  O=$D/lifted/margins/margin-$MARGIN
  $M diagnose calibrate $CC --episodes 200 --contact force-torsion --margin $MARGIN --out $O/calibration-grasp-centralized-sac-force-torsion-200.json > /dev/null
  $M diagnose bench $CC --calibration $O/calibration-grasp-centralized-sac-force-torsion-200.json --episodes 50 --out $O/bench-grasp-centralized-sac-force-torsion-200.json > $O/bench-grasp-centralized-sac-force-torsion-200.txt
  for SEED in 30000 40000; do
    $M diagnose bench $CC --calibration $O/calibration-grasp-centralized-sac-force-torsion-200.json --nominal-only --episodes 3000 --seed $SEED --per-episode --out /tmp/nominal.json > $O/nominal-$SEED-centralized-force-torsion-200.txt
  done
done
