# python3 trim.py RUNS [VARIANT...]: run directories as committed (see the head comment below)
import json, os, sys, glob
# Trims run directories for the repository: evaluation reports without example trajectories
# and landing-point lists; policies only where asked.
root = sys.argv[1]; keep = set(sys.argv[2:])
for d in glob.glob(f'{root}/var_*/'):
    name = os.path.basename(d.rstrip('/'))[4:]
    variant = name.rsplit('_s', 1)[0]
    for f in ('eval.json', 'eval_best.json'):
        p = d + f
        if os.path.exists(p):
            e = json.load(open(p))
            for s in e['speeds']:
                s.pop('example_trajectories', None)
                if isinstance(s.get('landing_points'), dict):
                    s['landing_points'].pop('points_m', None)
            json.dump(e, open(p, 'w'), indent=1)
    if os.path.exists(d + 'policy.llp'):
        os.remove(d + 'policy.llp')
    if variant not in keep and os.path.exists(d + 'policy_best.llp'):
        os.remove(d + 'policy_best.llp')
