import json, os, sys
# Means over seeds per variant: RUNS=runs SEEDS=0,1,2,3,4,5 python3 means.py annealbvper ... (default seeds 0,1,2)
base = os.environ.get('RUNS', 'runs')
print('| variant | policy | seeds | 0 m/s | 0.2 | 0.5 | 1.0 | mean | dist. at 0.5 m/s cm (mean over seeds that land) |')
print('|---|---|---|---|---|---|---|---|---|')
for variant in sys.argv[1:]:
    for which, f in (('last', 'eval.json'), ('best', 'eval_best.json')):
        evs = []
        for s in map(int, os.environ.get('SEEDS', '0,1,2').split(',')):
            p = f'{base}/var_{variant}_s{s}/{f}'
            if os.path.exists(p):
                evs.append(json.load(open(p)))
        if not evs:
            continue
        n = len(evs)
        per = [sum(e['speeds'][k]['success_rate'] for e in evs) / n for k in range(4)]
        mean = sum(e['mean_success_rate'] for e in evs) / n
        d = [x['mean_landing_distance_m'] for e in evs for x in e['speeds'] if abs((x['speed_mps'] or 0) - 0.5) < 1e-6 and x['mean_landing_distance_m'] is not None]
        dtxt = f'{100*sum(d)/len(d):.1f} ({len(d)} of {n})' if d else '-'
        print(f'| {variant} | {which} | {n} | ' + ' | '.join(f'{100*x:.1f}%' for x in per) + f' | {100*mean:.1f}% | {dtxt} |')
