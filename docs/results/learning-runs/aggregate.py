import json, glob, os, re, collections
rows=[]
for d in sorted(glob.glob('/tmp/exp/*_s[0-9]')):
    name=os.path.basename(d)
    m=re.match(r'(.+)_(previous-action|paper|disc[0-9.]+)_s(\d+)',name)
    algo,obs,seed=m.group(1),m.group(2),int(m.group(3))
    ev=os.path.join(d,'eval.json')
    log=open(d+'.train.log').read() if os.path.exists(d+'.train.log') else ''
    wall=re.search(r'wall_s ([\d.]+)',log)
    ms=[]
    for l in open(os.path.join(d,'metrics.jsonl')):
        try: ms.append(json.loads(l))
        except Exception: pass
    succ=[x['success'] for x in ms]
    first80=None
    for i in range(20,len(succ)+1):
        if sum(succ[i-20:i])>=16: first80=i; break
    r=dict(algo=algo,obs=obs,seed=seed,episodes=len(ms),wall=float(wall.group(1)) if wall else None,first80=first80,
           train_succ_last100=sum(succ[-100:])/max(1,len(succ[-100:])), updates=ms[-1]['updates_total'] if ms else 0)
    if os.path.exists(ev):
        e=json.load(open(ev))
        r['rates']={s['speed_mps']:s['success_rate'] for s in e['speeds']}
        r['mean']=e['mean_success_rate']
        times=[s['mean_time_s'] for s in e['speeds'] if s['mean_time_s'] is not None]
        # mean time over all successful landings, weighted by successes
        tw=sum((s['mean_time_s'] or 0)*s['successes'] for s in e['speeds']); n=sum(s['successes'] for s in e['speeds'])
        r['time']=tw/n if n else None
        s05=[s for s in e['speeds'] if abs((s['speed_mps'] or 0)-0.5)<1e-6][0]
        lp=s05['landing_points']
        r['lp']=lp
        dist_all=[]; 
        for s in e['speeds']:
            if s['mean_landing_distance_m'] is not None: dist_all.append((s['mean_landing_distance_m'],s['landing_points']['count']))
        r['dist_all']=sum(a*b for a,b in dist_all)/max(1,sum(b for a,b in dist_all)) if dist_all else None
        r['te']=s05['trajectory_errors']
        r['outcomes']={s['speed_mps']:s['outcomes'] for s in e['speeds']}
    rows.append(r)
def f(x,s=100,d=1): return '-' if x is None else f'{x*s:.{d}f}'
print('| algo | obs | seed | 0 m/s | 0.2 | 0.5 | 1.0 | mean | mean time s | landing dist. all speeds cm | 80% first at ep. | train success last 100 | updates | wall s |')
print('|---|---|---|---|---|---|---|---|---|---|---|---|---|---|')
for r in rows:
    if 'rates' not in r: 
        print(f"| {r['algo']} | {r['obs']} | {r['seed']} | (not evaluated) |"); continue
    rt=r['rates']
    print(f"| {r['algo']} | {r['obs']} | {r['seed']} | {f(rt.get(0.0))}% | {f(rt.get(0.2))}% | {f(rt.get(0.5))}% | {f(rt.get(1.0))}% | {f(r['mean'])}% | {f(r['time'],1,2)} | {f(r['dist_all'])} | {r['first80'] or 'never'} | {f(r['train_succ_last100'])}% | {r['updates']} | {f(r['wall'],1,0)} |")
print()
print('Landing points at 0.5 m/s (Table IV), cm:')
print('| algo | obs | seed | n | abs x | abs y | mean distance | sigma | safe landings |')
print('|---|---|---|---|---|---|---|---|---|')
for r in rows:
    if 'lp' not in r: continue
    lp=r['lp']
    ms=lambda m: '-' if m is None else f"{m['mean']*100:.1f} ± {m['std']*100:.1f}"
    print(f"| {r['algo']} | {r['obs']} | {r['seed']} | {lp['count']} | {ms(lp['abs_x_m'])} | {ms(lp['abs_y_m'])} | {f(lp['mean_distance_m'])} | {f(lp['sigma_m'])} | {lp['safe_landings']} |")
print()
print('Trajectory errors at 0.5 m/s, 10 successful landings (Table V), cm and cm/s:')
print('| algo | obs | seed | n | abs dx | abs dy | distance | abs dvx | abs dvy | speed |')
print('|---|---|---|---|---|---|---|---|---|---|')
for r in rows:
    te=r.get('te')
    if not te: 
        if 'lp' in r: print(f"| {r['algo']} | {r['obs']} | {r['seed']} | 0 | - | - | - | - | - | - |")
        continue
    g=lambda m: f"{m['mean']*100:.1f} ± {m['std']*100:.1f}"
    print(f"| {r['algo']} | {r['obs']} | {r['seed']} | {te['episodes']} | {g(te['abs_dx_m'])} | {g(te['abs_dy_m'])} | {g(te['distance_m'])} | {g(te['abs_dvx_mps'])} | {g(te['abs_dvy_mps'])} | {g(te['speed_mps'])} |")
print()
# per-algo means
agg=collections.defaultdict(list)
for r in rows:
    if 'rates' in r: agg[(r['algo'],r['obs'])].append(r)
print('Means over seeds:')
print('| algo | obs | seeds | 0 m/s | 0.2 | 0.5 | 1.0 | mean | mean time s | dist. at 0.5 m/s cm | safe at 0.5 |')
print('|---|---|---|---|---|---|---|---|---|---|---|')
for (a,o),rs in agg.items():
    avg=lambda k: sum(r['rates'].get(k,0) for r in rs)/len(rs)
    ts=[r['time'] for r in rs if r['time'] is not None]
    ds=[r['lp']['mean_distance_m'] for r in rs if r['lp']['mean_distance_m'] is not None]
    print(f"| {a} | {o} | {len(rs)} | {f(avg(0.0))}% | {f(avg(0.2))}% | {f(avg(0.5))}% | {f(avg(1.0))}% | {f(sum(r['mean'] for r in rs)/len(rs))}% | {f(sum(ts)/len(ts),1,2) if ts else '-'} | {f(sum(ds)/len(ds)) if ds else '-'} | {sum(r['lp']['safe_landings'] for r in rs)/len(rs):.0f} |")
print()
print('Outcomes per speed:')
for r in rows:
    if 'outcomes' in r: print(f"- {r['algo']} {r['obs']} s{r['seed']}: " + '; '.join(f"{k}: "+', '.join(f'{a}={b}' for a,b in v.items()) for k,v in r['outcomes'].items()))
