# show.py NAME...: per run, training landings per 50 episodes and test success (last / best) per speed.
import json, sys, os, collections
for name in sys.argv[1:]:
    d = f"runs/var_{name}"
    if not os.path.exists(f"{d}/metrics.jsonl"):
        continue
    L = [json.loads(l) for l in open(f"{d}/metrics.jsonl") if l.endswith("\n")]
    per50 = [sum(x['success'] for x in L[a:a+50]) for a in range(0, len(L), 50)]
    out = []
    for k in ("eval", "eval_best"):
        try:
            e = json.load(open(f"{d}/{k}.json"))
        except Exception:
            out.append("-"); continue
        rows = e.get("speeds") or e.get("results") or e
        try:
            sr = [round(100 * r["success_rate"]) for r in rows]
            dist = [r.get("landing", {}).get("mean_distance_m") for r in rows]
        except Exception:
            sr = str(list(e.keys()))[:80]; dist = None
        out.append(f"{sr}")
    print(f"{name:14s} {' '.join(f'{x:2d}' for x in per50)}  last {out[0]}  best {out[1]}")
