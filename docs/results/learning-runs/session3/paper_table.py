import json, os, sys
# Paper-style rows (Tables III and IV): RUNS=runs SEEDS=0,1,2 python3 paper_table.py td3v ta2 annealbvper
base = os.environ.get('RUNS', 'runs')
seeds = list(map(int, os.environ.get('SEEDS', '0,1,2').split(',')))
print('| variant | policy | seeds | mean success | mean time s | at 0.5 m/s | at 1.0 m/s | landing distance at 0.5 m/s cm | sigma cm | safe landings at 0.5 m/s (of 100) |')
print('|---|---|---|---|---|---|---|---|---|---|')
for variant in sys.argv[1:]:
    for which, f in (('last', 'eval.json'), ('best', 'eval_best.json')):
        evs = [json.load(open(p)) for s in seeds if os.path.exists(p := f'{base}/var_{variant}_s{s}/{f}')]
        if not evs:
            continue
        n = len(evs)
        sp = lambda e, v: next(x for x in e['speeds'] if abs((x['speed_mps'] or 0) - v) < 1e-6)
        # mean time over every successful landing of every seed and speed
        t_num = sum(x['mean_time_s'] * x['successes'] for e in evs for x in e['speeds'] if x['mean_time_s'] is not None)
        t_den = sum(x['successes'] for e in evs for x in e['speeds'] if x['mean_time_s'] is not None)
        d = [sp(e, 0.5)['mean_landing_distance_m'] for e in evs if sp(e, 0.5)['mean_landing_distance_m'] is not None]
        sig = [sp(e, 0.5)['landing_points']['sigma_m'] for e in evs if sp(e, 0.5).get('landing_points') and sp(e, 0.5)['landing_points'].get('sigma_m') is not None]
        safe = sum(sp(e, 0.5)['safe_landings'] for e in evs) / n
        fmt = lambda xs: f'{100*sum(xs)/len(xs):.1f}' if xs else '-'
        print(f"| {variant} | {which} | {n} | {100*sum(e['mean_success_rate'] for e in evs)/n:.1f}% | "
              + (f'{t_num/t_den:.2f}' if t_den else '-')
              + f" | {100*sum(sp(e,0.5)['success_rate'] for e in evs)/n:.1f}% | {100*sum(sp(e,1.0)['success_rate'] for e in evs)/n:.1f}% | {fmt(d)} | {fmt(sig)} | {safe:.1f} |")
