#!/bin/bash
# one.sh ALGO SEED [OBS]
B=/work/main/target/release/landing-lab
A=$1; S=$2; O=${3:-previous-action}
D=/tmp/exp/${A}_${O}_s${S}
start=$(date +%s.%N)
$B train --algo $A --scenario b --episodes 400 --seed $S --observation $O --config /tmp/exp/final.json --out $D --quiet > $D.train.log 2>&1
end=$(date +%s.%N)
echo "wall_s $(echo "$end - $start" | bc)" >> $D.train.log
$B evaluate --policy $D/policy.llp --trials 100 --seed 0 --json $D/eval.json > $D.eval.log 2>&1
