# paired.py A B SEEDS [policy]: per seed, A's and B's landing distance at 0.5 m/s and mean test
# success (best-by-validation policy unless policy = last), then the mean paired difference
# A - B, its standard error and t, and on how many seeds A was closer. RUNS: where run.sh wrote
# the runs, a colon-separated list searched in order (default runs).
import json, math, os, sys
a, b, seeds = sys.argv[1], sys.argv[2], [int(s) for s in sys.argv[3].split(',')]
f = 'eval.json' if len(sys.argv) > 4 and sys.argv[4] == 'last' else 'eval_best.json'
bases = os.environ.get('RUNS', 'runs').split(':')
def load(v, s):
    p = next(p for p in (f'{b}/var_{v}_s{s}/{f}' for b in bases) if os.path.exists(p))
    e = json.load(open(p))
    d = next(x['mean_landing_distance_m'] for x in e['speeds'] if abs((x['speed_mps'] or 0) - 0.5) < 1e-6)
    return 100 * d, 100 * e['mean_success_rate']
diffs, sdiffs, closer = [], [], 0
for s in seeds:
    (da, sa), (db, sb) = load(a, s), load(b, s)
    diffs.append(da - db); sdiffs.append(sa - sb); closer += da < db
    print(f'seed {s:2d}: {a} {da:5.1f} cm {sa:5.1f} %   {b} {db:5.1f} cm {sb:5.1f} %')
def stats(x):
    n = len(x); m = sum(x) / n
    sd = math.sqrt(sum((v - m) ** 2 for v in x) / (n - 1)) if n > 1 else float('nan')
    return m, sd / math.sqrt(n)
(m, se), (ms, ses) = stats(diffs), stats(sdiffs)
print(f'{len(seeds)} seeds ({f}): distance {a} - {b} = {m:+.2f} cm (s.e. {se:.2f}, t = {m / se:.2f}); {a} closer on {closer} of {len(seeds)}; success {ms:+.2f} points (s.e. {ses:.2f})')
