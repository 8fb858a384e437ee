#!/usr/bin/env python3
"""Fast recost of the four presets against its recording run and a detailed run, whole process (docs/fidelity.md,
"Fast recost speed (session 12)"): per job and repetition, each binary in turn records a fast run, runs detailed
(with `detailed` last), and re-costs its own recording fast; CPU = user + sys from the children's rusage, and wall.
Checks every preset's recost stats against its run's (host_* aside) and prints a markdown table of medians.

  scripts/recost_speed_presets.py WxH REPEATS JOB[,JOB...] [detailed]     (jobs: default, helmet-forward, spheres-merged)
Binaries: $MAIN_TESSERA (main's build) and $TESSERA (default build/apps/tessera); scenes from /work/shared/scenes; output under $WORK.
"""
import json, os, resource, subprocess, sys, time, statistics, shutil
S = "/work/shared/scenes"; P = "desktop-imr,mali-g710-like,adreno-740-like,apple-like"
H = S + "/DamagedHelmet/glTF-Binary/DamagedHelmet.glb"; SP = S + "/MetalRoughSpheresNoTextures/glTF-Binary/MetalRoughSpheresNoTextures.glb"
BINS = {"main": os.environ.get("MAIN_TESSERA", "/work/wt-merge11/build/apps/tessera"), "this": os.environ.get("TESSERA", "build/apps/tessera")}
JOBS = {"default": ["--camera", "0"], "helmet-forward": ["--scene", H],
        "spheres-merged": ["--scene", SP, "--workload", "deferred", "--set", "merge=subpass"]}
size = sys.argv[1]; w, h = size.split("x"); reps = int(sys.argv[2]); jobs = sys.argv[3].split(",")
detailed = len(sys.argv) > 4 and sys.argv[4] == "detailed"
W = os.environ.get("WORK", "/tmp/recost_speed_presets") + "/" + size
def timed(cmd):
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN); t0 = time.perf_counter()
    o = subprocess.run(cmd, capture_output=True, text=True); wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if o.returncode: raise SystemExit("failed: %s\n%s" % (" ".join(cmd), o.stderr))
    return (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime), wall, o.stdout
def strip(j):
    if isinstance(j, dict): return {k: strip(v) for k, v in j.items() if not k.startswith("host_")}
    if isinstance(j, list): return [strip(x) for x in j]
    return j
res = {}
for job in jobs:
    base = JOBS[job] + ["--lights", "16", "--width", w, "--height", h, "--arch", P]
    for r in range(reps):
        for b, T in BINS.items():
            d = "%s/%s/%s" % (W, job, b); os.makedirs(d, exist_ok=True); ev = d + "/run.tsev"
            for sub in ("run", "det", "rc"): shutil.rmtree(d + "/" + sub, ignore_errors=True)
            rec = timed([T, "run"] + base + ["--fidelity", "fast", "--record-events", ev, "--out", d + "/run"])
            det = timed([T, "run"] + base + ["--fidelity", "detailed", "--outputs", "default", "--out", d + "/det"]) if detailed else (float("nan"), float("nan"), "")
            rc = timed([T, "recost", ev, "--fidelity", "fast", "--out", d + "/rc"])
            for a in P.split(","):
                if strip(json.load(open(d + "/run/%s/stats.json" % a))) != strip(json.load(open(d + "/rc/%s/stats.json" % a))):
                    raise SystemExit("%s %s %s: recost differs from its run" % (job, b, a))
            line = [l for l in rc[2].splitlines() if "fast inputs" in l]
            res.setdefault((job, b), []).append((rec[:2], det[:2], rc[:2], os.path.getsize(ev), line[0] if line else ""))
            print(job, b, "rec %.2f/%.2f det %.2f/%.2f recost %.3f/%.3f" % (rec[0], rec[1], det[0], det[1], rc[0], rc[1]), flush=True)
print("load", open("/proc/loadavg").read().strip())
print("| job %s | binary | .tsev MB | fast recording run CPU (wall) s | detailed run CPU (wall) s | fast recost CPU (wall) s | recording / recost CPU (wall) | detailed / recost CPU (wall) |" % size)
print("|---|---|---|---|---|---|---|---|")
for (job, b), v in res.items():
    m = lambda k, i: statistics.median(x[k][i] for x in v)
    print("| %s | %s | %.1f | %.2f (%.2f) | %.2f (%.2f) | %.3f (%.3f) | %.0fx (%.0fx) | %.0fx (%.0fx) |" % (job, b, v[0][3] / 1e6, m(0, 0), m(0, 1), m(1, 0), m(1, 1), m(2, 0), m(2, 1),
          m(0, 0) / m(2, 0), m(0, 1) / m(2, 1), m(1, 0) / m(2, 0), m(1, 1) / m(2, 1)))
