# bias.py NAME...: per run and test speed, the mean landing point in the LP frame (signed, cm)
# and the scatter around it (std of x and y, cm), from the evaluation reports' landing points
# (last and best-by-validation policy; reports whose policy lands under 90 % are skipped).
import json, os, sys


def point_stats(pts):
    """Mean (x, y) of landing points and the std of each axis around it, in metres."""
    n = len(pts)
    mx, my = sum(x for x, _ in pts) / n, sum(y for _, y in pts) / n
    sx = (sum((x - mx) ** 2 for x, _ in pts) / n) ** 0.5
    sy = (sum((y - my) ** 2 for _, y in pts) / n) ** 0.5
    return mx, my, sx, sy


if __name__ == "__main__":
    for name in sys.argv[1:]:
        for f in ("eval.json", "eval_best.json"):
            p = f"runs/var_{name}/{f}"
            if not os.path.exists(p):
                continue
            e = json.load(open(p))
            if e["mean_success_rate"] < 0.9:
                continue
            row = []
            for s in e["speeds"]:
                pts = s["landing_points"].get("points_m") or []
                if not pts:
                    row.append("-")
                    continue
                mx, my, sx, sy = point_stats(pts)
                row.append(f"{s['speed_mps']:.1f} m/s: {100 * mx:+5.1f}, {100 * my:+5.1f} ({100 * sx:.1f}, {100 * sy:.1f})")
            print(f"{name:12s} {f[:-5]:9s}  " + " | ".join(row))
