#!/usr/bin/env python3
"""Fast recost against the run that recorded it, whole process against whole process (docs/fidelity.md,
"Fast recost speed"). Per job: N recording runs (`run --record-events`) and N `recost --fidelity fast`,
each timed by the kernel's rusage of the child; prints a markdown table of medians (CPU = user + sys, and wall) and checks that
the recost's stats equal the run's (host_* aside).

  scripts/recost_speed.py --tessera build/apps/tessera --helmet PATH/DamagedHelmet.glb [--repeat 3] [--work DIR]
"""
import argparse, json, os, resource, statistics, subprocess, tempfile, time


def timed(cmd):
    # CPU of the child from the rusage of waited-for children (microseconds; /usr/bin/time resolves
    # 10 ms): one child at a time, so the difference is this one's. Wall around it.
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    out = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if out.returncode != 0:
        raise SystemExit(f"failed: {' '.join(cmd)}\n{out.stderr}")
    return wall, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime), out.stdout


def strip(j):
    if isinstance(j, dict):
        return {k: strip(v) for k, v in j.items() if not k.startswith("host_")}
    if isinstance(j, list):
        return [strip(x) for x in j]
    return j


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--tessera", default="build/apps/tessera")
    ap.add_argument("--helmet", required=True)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--work", default=tempfile.mkdtemp(prefix="recost_speed_"))
    a = ap.parse_args()
    jobs = [
        ("default job (forward, 1280x720)", []),
        ("DamagedHelmet forward, 640x360", ["--scene", a.helmet, "--width", "640", "--height", "360"]),
        ("DamagedHelmet deferred + gtao, 1280x720", ["--scene", a.helmet, "--workload", "deferred", "--effects", "gtao"]),
    ]
    print("| job | .tsev (MB) | recording run: CPU s (wall) | fast recost: CPU s (wall) | speed-up CPU (wall) | fast recost CPU, min-max (s) | passes from fast inputs |")
    print("|---|---|---|---|---|---|---|")
    for k, (name, args) in enumerate(jobs):
        d = os.path.join(a.work, f"job{k}")
        ev = os.path.join(d, "run.tsev")
        os.makedirs(d, exist_ok=True)
        runs, recs = [], []
        line = ""
        for i in range(a.repeat):
            w, c, _ = timed([a.tessera, "run"] + args + ["--record-events", ev, "--out", os.path.join(d, "run")])
            runs.append((w, c))
            w, c, out = timed([a.tessera, "recost", ev, "--fidelity", "fast", "--out", os.path.join(d, "recost")])
            recs.append((w, c))
            line = [l for l in out.splitlines() if "fast inputs" in l][0]
        same = strip(json.load(open(os.path.join(d, "run", "stats.json")))) == strip(json.load(open(os.path.join(d, "recost", "stats.json"))))
        if not same:
            raise SystemExit(f"{name}: recost stats differ from the run's")
        rw, rc = statistics.median(r[0] for r in runs), statistics.median(r[1] for r in runs)
        fw, fc = statistics.median(r[0] for r in recs), statistics.median(r[1] for r in recs)
        passes = line.split("fast inputs: ")[1].split(" passes")[0]
        mb = os.path.getsize(ev) / 1e6
        lo, hi = min(r[1] for r in recs), max(r[1] for r in recs)
        print(f"| {name} | {mb:.1f} | {rc:.2f} ({rw:.2f}) | {fc:.3f} ({fw:.2f}) | {rc / fc:.0f}x ({rw / fw:.0f}x) | {lo:.3f}-{hi:.3f} | {passes} |")


if __name__ == "__main__":
    main()
