#!/bin/bash
# var.sh NAME CONFIG ALGO SEED
B=/work/main/target/release/landing-lab
D=/tmp/exp/var_$1
start=$(date +%s.%N)
$B train --algo $3 --scenario b --episodes 400 --seed $4 --config $2 --out $D --quiet > $D.train.log 2>&1
end=$(date +%s.%N)
echo "wall_s $(echo "$end - $start" | bc)" >> $D.train.log
$B evaluate --policy $D/policy.llp --trials 100 --seed 0 --json $D/eval.json > $D.eval.log 2>&1
