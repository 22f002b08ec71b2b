import json, os, sys
# Table rows of the session-2 runs: RUNS=runs python3 aggregate.py wide_s0 wide_s1 ... (run names)
base = os.environ.get('RUNS', 'runs')  # where run.sh wrote var_<name>_s<seed>/
rows = []
def fmt_eval(path):
    e = json.load(open(path))
    sp = e['speeds']
    succ = [x['success_rate'] for x in sp]
    d05 = next((x['mean_landing_distance_m'] for x in sp if abs((x['speed_mps'] or 0) - 0.5) < 1e-6), None)
    times = [x['mean_time_s'] for x in sp if x['mean_time_s'] is not None]
    dall = [(x['mean_landing_distance_m'], x['successes']) for x in sp if x['mean_landing_distance_m'] is not None]
    return succ, e['mean_success_rate'], d05, (sum(times)/len(times) if times else None)
def curve(path):
    ls = [json.loads(l) for l in open(path)]
    per50 = [sum(m['success'] for m in ls[k:k+50]) for k in range(0, len(ls), 50)]
    first80 = None
    for i in range(19, len(ls)):
        if sum(m['success'] for m in ls[i-19:i+1]) >= 16:
            first80 = i + 1; break
    return per50, first80
names = sys.argv[1:]
print('| variant | seed | policy | 0 m/s | 0.2 | 0.5 | 1.0 | mean | mean time s | dist. at 0.5 m/s cm | 80% first at ep. | train successes per 50 ep. | wall s |')
print('|---|---|---|---|---|---|---|---|---|---|---|---|---|')
for n in names:
    d = f'{base}/var_{n}'
    if not os.path.exists(f'{d}/eval.json'):
        continue
    variant, seed = n.rsplit('_s', 1)
    wall = next((l.split()[1] for l in open(f'{d}.train.log') if l.startswith('wall_s')), '-')
    per50, f80 = curve(f'{d}/metrics.jsonl')
    for which, f in (('last', 'eval.json'), ('best', 'eval_best.json')):
        p = f'{d}/{f}'
        if not os.path.exists(p):
            continue
        succ, mean, d05, t = fmt_eval(p)
        print(f"| {variant} | {seed} | {which} | " + ' | '.join(f'{100*s:.0f}%' for s in succ) + f" | {100*mean:.1f}% | {t:.2f} | " .replace('None','-') + (f'{100*d05:.1f}' if d05 else '-') + f" | {f80 or 'never'} | {' '.join(map(str, per50))} | {float(wall):.0f} |" if t is not None else
              f"| {variant} | {seed} | {which} | " + ' | '.join(f'{100*s:.0f}%' for s in succ) + f" | {100*mean:.1f}% | - | - | {f80 or 'never'} | {' '.join(map(str, per50))} | {float(wall):.0f} |")
