import json, sys, numpy as np
p = sys.argv[1]
d = json.load(open(f"/work/runs/s12/{p}_t3.json"))
held = {"T4", "T8", "L1"}
rows = d["rows"]
for t in ("translated", "xray"):
    for m in ("NCC", "NCC_GRAD"):
        sel = [r for r in rows if r["target"] == t and r["metric"] == m]
        h = [r["mean_mm"] for r in sel if r["level"] in held]; tr = [r["mean_mm"] for r in sel if r["level"] not in held]
        sh = [r["success_rate"] for r in sel if r["level"] in held]
        print(f"{p} {t:10s} {m:8s} held-out {np.mean(h):.2f} mm ({100*np.mean(sh):.0f}% <2mm)  train {np.mean(tr):.2f} mm  per level " +
              " ".join(f"{r['level']}:{r['mean_mm']:.1f}" for r in sel))
try:
    d = json.load(open(f"/work/runs/s12/{p}_t1.json"))
    for v in ("pa", "lat"):
        if v in d:
            print(p, v, "SSIM held/train %.3f/%.3f NCC %.3f/%.3f gain %.2f" % (d[v]["heldout"]["ssim_mean"], d[v]["train"]["ssim_mean"], d[v]["heldout"]["ncc_mean"], d[v]["train"]["ncc_mean"], d[v]["heldout"]["middle_position_gain"]))
except FileNotFoundError:
    pass
