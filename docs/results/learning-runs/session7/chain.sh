#!/bin/bash
# chain.sh PID QUEUE: wait for process PID to end, then run QUEUE two at a time with /tmp/ll7.
while kill -0 $1 2>/dev/null; do sleep 5; done
LANDING_LAB=${LANDING_LAB:-/tmp/ll7} OUT=runs xargs -P 2 -L 1 nice -n 10 bash -c 'SCEN=$0 bash ../session4/run.sh "$@"' < $2 > $2.log 2>&1
