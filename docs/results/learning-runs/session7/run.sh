#!/bin/bash
# SCEN=a|b run.sh NAME CONFIG ALGO SEED: train on scenario $SCEN (default B) for 400 episodes, then evaluate the
# last policy and the best one by validation (100 trials per test speed, seed 0).
# LANDING_LAB: the binary (default target/release/landing-lab); OUT: where runs go (default runs).
B=${LANDING_LAB:-target/release/landing-lab}
D=${OUT:-runs}/var_$1
start=$(date +%s.%N)
mkdir -p "${OUT:-runs}"
$B train --algo $3 --scenario ${SCEN:-b} --episodes 400 --seed $4 --config $2 --out $D --quiet > $D.train.log 2>&1
end=$(date +%s.%N)
echo "wall_s $(echo "$end - $start" | bc)" >> $D.train.log
$B evaluate --policy $D/policy.llp --trials 100 --seed 0 --json $D/eval.json > $D.eval.log 2>&1
[ -f $D/policy_best.llp ] && $B evaluate --policy $D/policy_best.llp --trials 100 --seed 0 --json $D/eval_best.json > $D.eval_best.log 2>&1
