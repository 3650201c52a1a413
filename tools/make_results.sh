#!/usr/bin/env bash
# Regenerate the tables and plots of docs/results.md from the run folders of the sessions that
# trained them (runs/ is not committed: rerun the training commands in docs/results.md first).
#
#   tools/make_results.sh
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
R=docs/results
mkdir -p "$R"
M="tools/venv.sh modbot"
P="tools/venv.sh python"

# 1. The paper's headline: decentralized single SAC (split heads) vs centralized SAC, 2 seeds.
FIRST=(runs/first-result/split-sac-seed0 runs/first-result/split-sac-seed1
       runs/first-result/centralized-sac-seed0 runs/first-result/centralized-sac-seed1)
$M plot "${FIRST[@]}" --out "$R/first-result.png" \
  --title "split-sac vs centralized-sac, identical hyper-parameters (thin: each seed)"
$P tools/report_runs.py "${FIRST[@]}" --episodes 20 > "$R/first-result.md"

# 2. The reach learning check: two SAC agents vs one, 3 seeds each.
REACH=(runs/reach-base/reach-two-sac-seed{0,1,2} runs/reach-base/reach-centralized-sac-seed{0,1,2})
$M plot "${REACH[@]}" --out "$R/reach.png" --title "reach: two SAC agents vs one"
$P tools/report_runs.py "${REACH[@]}" --episodes 50 > "$R/reach.md"

# 3. The default fault sweep: grasp-and-lift (scripted expert and the two seed-0 SAC runs) and
#    reach (3 seeds of each policy, pooled per experiment).
$M faults sweep runs/first-result/centralized-sac-seed0 runs/first-result/split-sac-seed0 \
  --policy scripted --workers 2 --out "$R/sweep-grasp"
$M faults sweep "${REACH[@]}" --workers 2 --out "$R/sweep-reach"

# 4. Re-adaptation of the two-agent reach policy (seed 0: the shipped one; seeds 1 and 2:
#    runs/reach-base), affected agent only vs all agents, pooled over the 3 seeds.
for fault in weak-joint3 swapped-wrist; do
  ADAPT=(runs/adapt/$fault-affected runs/adapt/$fault-affected-seed{1,2}
         runs/adapt/$fault-all runs/adapt/$fault-all-seed{1,2})
  $M plot "${ADAPT[@]}" --out "$R/adapt-$fault.png" \
    --title "adaptation under $fault: affected agent only vs all agents (3 seeds)"
  $P tools/report_adaptation.py "${ADAPT[@]}" > "$R/adapt-$fault.md"
done

# 5. Learned grasp-and-lift (task preset `learn`, docs/training.md): 3 seeds each of grasp/two-sac
#    and grasp/centralized-sac (runs/bench1, one process per core) and grasp/three-sac
#    (runs/bench3, capped at 60 K steps this session); trained by
#      tools/venv.sh modbot bench learn grasp/two-sac grasp/centralized-sac --seeds 0 1 2 --out runs/bench1
#      tools/venv.sh modbot bench learn grasp/three-sac --steps 60000 --seeds 0 1 2 --workers 1 --out runs/bench3
$M bench learn --report runs/bench1/grasp-two-sac/seed{0,1,2} \
  runs/bench1/grasp-centralized-sac/seed{0,1,2} --out "$R/grasp-learn"
if compgen -G "runs/bench3/grasp-three-sac/seed*" >/dev/null; then
  $M bench learn --report runs/bench3/grasp-three-sac/seed* --out "$R/grasp-learn-three-sac"
fi

# 6. Ablation at a fixed 50 K-step budget: each switch removed from grasp/two-sac, 3 seeds
#    (runs/bench2, `modbot bench learn grasp/ablation/no-demos grasp/ablation/no-layer-norm
#    grasp/ablation/paper-timing grasp/ablation/paper-updates --seeds 0 1 2 --workers 1 --out runs/bench2`);
#    the reference with every switch is grasp/two-sac itself (runs/bench1), read up to 50 K.
$M bench learn --report runs/bench1/grasp-two-sac/seed{0,1,2} runs/bench2/*/seed* \
  --at 50000 --out "$R/grasp-ablation"

# 7. Faults on the learned grasp-and-lift policies, 3 seeds each, paired comparisons per cell.
GRASP=(runs/bench1/grasp-two-sac/seed{0,1,2} runs/bench1/grasp-centralized-sac/seed{0,1,2}
       runs/bench3/grasp-three-sac/seed{0,1,2})
$M faults sweep "${GRASP[@]}" --policy scripted --sweep grasp --workers 2 --out "$R/sweep-grasp-learn"
$M faults sweep "${GRASP[@]}" --policy scripted --sweep grasp-onset --workers 2 --out "$R/sweep-grasp-onset"
for s in sweep-grasp-learn sweep-grasp-onset; do
  $M faults compare "$R/$s" --a grasp-two-sac --b grasp-centralized-sac --out "$R/$s/paired.md"
  $M faults compare "$R/$s" --a grasp-three-sac --b grasp-centralized-sac \
    --out "$R/$s/paired-three-sac.md"
done

# 8. Re-adaptation on the learned grasp-and-lift policies (parents: the runs of §5), 3 faults ×
#    3 seeds × (two-sac affected-only, two-sac all, centralized fine-tuned), 15 K steps each,
#    continuing each parent's recipe (its replay buffers and its nominal demonstrations):
#    made by the former tools/adapt_study.py (docs/results.md §8); today the same settings are
#    the study adapt-grasp, which trains its parents first:
#      tools/venv.sh modbot study run adapt-grasp --out runs/studies/adapt-grasp
if [[ -d runs/studies/adapt-grasp ]]; then
  $M study report runs/studies/adapt-grasp --out "$R/studies/adapt-grasp"
fi

# 9. The reproduction study on the learnable grasp-and-lift (scenarios/studies/reproduce-learn):
#    its output folder is committed (journal, tables, small policy copies; the run folders with
#    replay buffers stay in its work/ folder, ignored by git), so a later sitting continues it:
#      tools/venv.sh modbot study run reproduce-learn --out docs/results/studies/reproduce-learn
$M study report "$R/studies/reproduce-learn"

# 10. Stability: grasp/two-sac and grasp/centralized-sac deploying an averaged actor
#     (scenarios/studies/stability), 5 seeds each; its output folder is committed:
#      tools/venv.sh modbot study run stability --out runs/studies/stability --workers 2
$M study report "$R/studies/stability"
