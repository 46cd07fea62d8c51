import json, sys, numpy as np
held = {"T4", "T8", "L1"}
for p in sys.argv[1:]:
    d = json.load(open(p))
    for stage in ("initial", "registered", "final"):
        h = [np.mean(r[f"{stage}_landmark_mm"]) for v in d["variants"] for r in v["rows"] if r["level"] in held]
        t = [np.mean(r[f"{stage}_landmark_mm"]) for v in d["variants"] for r in v["rows"] if r["level"] not in held]
        print(f"{p.split('/')[-1]:22s} {stage:10s} held-out {np.mean(h):.2f} mm (n={len(h)})  training levels {np.mean(t):.2f} mm (n={len(t)})")
