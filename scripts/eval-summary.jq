# Means over seeds of `landing-lab evaluate --json` reports (one report per seed), the figures of
# the paper's Tables III and IV. Read the reports with `jq -s`:
#   jq -s -f scripts/eval-summary.jq runs/lcs_s*/eval_best.json
# Success rates in %, times in s, distances in cm.
# - mean_time_s: over every successful test landing of every report and speed (Table III).
# - landing_distance_0_5_cm, sigma_0_5_cm: the per-report mean landing distance and sigma at
#   0.5 m/s (Table IV), averaged over the reports that reached the LP's height there
#   (`landing_reports` of `reports`).
# - safe_landings_0_5: safe landings per 100 test episodes at 0.5 m/s.
def at($v): .speeds[] | select(.speed_mps == $v);
def mean: if length > 0 then add / length else null end;
def pct: if . == null then null else (. * 1000 | round) / 10 end;
. as $reports
| ($reports | map(at(0.5).mean_landing_distance_m | select(. != null))) as $dist
| ($reports | map(at(0.5).landing_points.sigma_m? | select(. != null))) as $sigma
| ($reports | map(.speeds[] | select(.mean_time_s != null))) as $landed
| ($landed | map(.successes) | add // 0) as $successes
| {
    reports: ($reports | length),
    mean_success_pct: ($reports | map(.mean_success_rate) | mean | pct),
    success_pct_by_speed: ([$reports[0].speeds[].speed_mps]
      | map(. as $v | {key: tostring, value: ($reports | map(at($v).success_rate) | mean | pct)})
      | from_entries),
    mean_time_s: (if $successes > 0
      then ($landed | map(.mean_time_s * .successes) | add) / $successes * 100 | round / 100
      else null end),
    landing_distance_0_5_cm: ($dist | mean | pct),
    sigma_0_5_cm: ($sigma | mean | pct),
    landing_reports: ($dist | length),
    safe_landings_0_5: ($reports | map(at(0.5).safe_landings) | mean | . * 10 | round / 10)
  }
