#!/usr/bin/env bash
# Checks that the learner wiring tests catch the mistakes they name: applies each mutation to
# learner/update_batch.cc (the batch assembly: GAE, critic inputs, values, advantages) in turn, rebuilds learner_test, runs the wiring and GAE tests and expects a
# failure; restores the file after each (and on exit). A mutation whose pattern no longer matches
# (the code moved) fails the check, so it cannot silently stop checking; .ci/run runs it. Needs a
# configured build/ (scripts/build.sh).
#   bash scripts/mutation_check.sh
set -euo pipefail
cd "$(dirname "$0")/.."
src=learner/update_batch.cc
backup="$(mktemp)"
cp "$src" "$backup"
restore() { cp "$backup" "$src"; touch "$src"; }
trap restore EXIT

# name | sed expression on update_batch.cc
MUTATIONS=(
  "constant gamma instead of gamma^tau|s/GaeStep{get(t), t.gamma_pow,/GaeStep{get(t), 0.99,/"
  "V(s') from the transition's own state|s/const std::vector<float>\& s = next ? t->next_state : t->state;/const std::vector<float>\& s = next ? t->state : t->state;/"
  "no ValueNorm de-normalization|s/use_valuenorm ? norm.Denormalize(\([ab]\)) : [ab];/(use_valuenorm \&\& false) ? norm.Denormalize(\1) : \1;/"
  "truncation treated as termination|s/GaeStep{get(t), t.gamma_pow, t.terminated, t.truncated,/GaeStep{get(t), t.gamma_pow, t.terminated || t.truncated, t.truncated,/"
  "the combined advantage standardized again|s/adv = (adv - lagrange \* standardized(1)) \/ (1.0 + lagrange);/adv = Standardize((adv - lagrange * standardized(1)) \/ (1.0 + lagrange), nullptr);/"
)
caught=0
for m in "${MUTATIONS[@]}"; do
  IFS='|' read -r name expr <<< "$m"
  cp "$backup" "$src"
  sed -i "$expr" "$src"
  if cmp -s "$backup" "$src"; then echo "mutation_check: '$name' did not apply (the code moved?)" >&2; exit 1; fi
  if ! cmake --build build --target learner_test -j "$(nproc)" > /tmp/mutation_build.log 2>&1; then
    echo "mutation_check: '$name' does not build (see /tmp/mutation_build.log)" >&2; exit 1
  fi
  if build/bin/learner_test --gtest_filter='LearnerWiringTest.*:LagrangianTest.*' > /dev/null 2>&1; then
    echo "mutation_check: NOT caught: $name"
  else
    echo "mutation_check: caught: $name"
    caught=$((caught + 1))
  fi
done
restore
cmake --build build --target learner_test -j "$(nproc)" > /dev/null
echo "mutation_check: $caught of ${#MUTATIONS[@]} mutations caught"
[ "$caught" -eq "${#MUTATIONS[@]}" ]
