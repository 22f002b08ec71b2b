# offsets.py VARIANT SEEDS: over the seeds' best-by-validation policies, the mean landing point's
# |x| and |y| (LP frame, cm; x along the UGV's heading) at 0.5 m/s and the scatter (std per axis)
# around it, averaged over seeds; needs untrimmed reports (landing points). RUNS=runs by default.
import json, os, sys
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'session8'))
from bias import point_stats
base = os.environ.get('RUNS', 'runs')
v, seeds = sys.argv[1], [int(s) for s in sys.argv[2].split(',')]
rows = []
for s in seeds:
    e = json.load(open(f'{base}/var_{v}_s{s}/eval_best.json'))
    sp = next(x for x in e['speeds'] if abs((x['speed_mps'] or 0) - 0.5) < 1e-6)
    pts = sp['landing_points'].get('points_m') or []
    mx, my, sx, sy = point_stats(pts)
    rows.append((abs(mx), abs(my), sx, sy))
k = len(rows)
mean = [100 * sum(r[i] for r in rows) / k for i in range(4)]
print(f'{v} seeds {sys.argv[2]}: |mean x| {mean[0]:.1f}, |mean y| {mean[1]:.1f}, std x {mean[2]:.1f}, std y {mean[3]:.1f} cm; seeds with |mean y| > 2 cm: {sum(r[1] > 0.02 for r in rows)} of {k}')
