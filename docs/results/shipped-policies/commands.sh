# The shipped grasp policies on 200 fresh episode seeds (4000000+: apart from the in-training
# evaluations' 1000000+, `modbot evaluate`'s default 2000000+ and ship_policy.py's 3000000+),
# from the repository root. README.md and docs/results.md §5 quote them.
set -e
cd "$(dirname "${BASH_SOURCE[0]}")/../../.."
for p in two-sac centralized-sac; do
  tools/venv.sh modbot evaluate modbot/examples/grasp-$p --episodes 200 --seed 4000000 --json > docs/results/shipped-policies/evaluate-grasp-$p-200.json
done
