#!/usr/bin/env python3
"""Figures of the post chain (docs/post.md).

Runs, on the default scene at W x H (default 1920x1080), camera 0, 3 frames (so auto-exposure adapts),
deferred lighting, every architecture preset at once:
  chain:   --effects bloom,auto-exposure,tonemap,grade,dof,motion-blur (all post effects)
  dof-*:   --effects dof with each dof.method
  mb-*:    camera 1 (the dolly), --effects motion-blur with each motion-blur.method
  base:    no effects (the frame the chain is added to)
and prints markdown tables: per effect (the passes it adds) host ms and, per architecture, cycles, DRAM
bytes by category and the tile memory of its passes; then the DOF and motion-blur methods side by side.
Runs that already have their stats are reused.

  python3 scripts/post_figures.py --out /tmp/post_figures [--tessera build/apps/tessera] [--width 1920 --height 1080]
"""
import argparse
import json
import os
import subprocess
import sys

ARCHS = ["desktop-imr", "mali-g710-like", "adreno-740-like", "apple-like"]

# Which passes belong to which effect (by name prefix).
EFFECT_PASSES = {
    "sanitise": ["post_sanitise"],
    "dof": ["dof_"],
    "motion-blur": ["motion_blur"],
    "bloom": ["bloom_"],
    "auto-exposure": ["auto_exposure"],
    "tonemap": ["tonemap"],
    "grade": ["grade"],
    "tonemap+grade": ["tonemap", "grade"],
}

# The DOF comparison with a shallow depth of field: an 85 mm lens at f/1.4 focused on the boxes (8 m).
DOF_LOOK = ["dof.fstop=1.4", "dof.focus_m=8", "dof.focal_mm=85"]

RUNS = {
    "base": (["--camera", "0"], []),
    "chain": (["--camera", "0", "--effects", "bloom,auto-exposure,tonemap,grade,dof,motion-blur"], ["grade.lut={lut}"]),
    "chain-cam1": (["--camera", "1", "--effects", "gtao,bloom,auto-exposure,tonemap,grade,dof,motion-blur"], ["grade.lut={lut}"]),
    "dof-gather": (["--camera", "0", "--effects", "dof"], ["dof.method=gather"] + DOF_LOOK),
    "dof-separable": (["--camera", "0", "--effects", "dof"], ["dof.method=separable"] + DOF_LOOK),
    "dof-scatter": (["--camera", "0", "--effects", "dof"], ["dof.method=scatter"] + DOF_LOOK),
    "grade-apart": (["--camera", "0", "--effects", "grade"], ["grade.lut={lut}"]),
    "grade-subpass": (["--camera", "0", "--effects", "grade"], ["grade.lut={lut}", "grade.merge=subpass"]),
    "mb-none": (["--camera", "1"], []),
    "mb-simple": (["--camera", "1", "--effects", "motion-blur"], ["motion-blur.method=simple"]),
    "mb-reconstruction": (["--camera", "1", "--effects", "motion-blur"], ["motion-blur.method=reconstruction"]),
}


def write_look_lut(path, n=17):
    """A warm 'look' LUT in sRGB encoding: a gentle S-curve, red lifted, blue lowered."""
    with open(path, "w") as f:
        f.write('TITLE "tessera warm look"\nLUT_3D_SIZE %d\n' % n)
        for b in range(n):
            for g in range(n):
                for r in range(n):
                    def s_curve(x):
                        return x * x * (3 - 2 * x) * 0.35 + x * 0.65
                    rr, gg, bb = r / (n - 1), g / (n - 1), b / (n - 1)
                    f.write("%.6f %.6f %.6f\n" % (min(1.0, s_curve(rr) * 1.04 + 0.01), s_curve(gg), s_curve(bb) * 0.94))


def run(tessera, out, name, args, sets, w, h):
    d = os.path.join(out, name)
    if os.path.exists(os.path.join(d, ARCHS[0], "stats.json")):
        return d
    cmd = [tessera, "run", "--workload", "deferred", "--frames", "3", "--width", str(w), "--height", str(h),
           "--arch", ",".join(ARCHS), "--out", d] + args
    for s in sets:
        cmd += ["--set", s]
    print("+", " ".join(cmd), file=sys.stderr)
    subprocess.run(cmd, check=True)
    return d


def passes(d, arch):
    with open(os.path.join(d, arch, "stats.json")) as f:
        return json.load(f)["passes"]


def belongs(p, effect):
    return any(p["name"].startswith(pre) for pre in EFFECT_PASSES[effect])


def sum_of(ps, key):
    return sum(p.get(key, 0) or 0 for p in ps)


def dram(ps):
    cats = {}
    for p in ps:
        for k, v in (p.get("dram_bytes") or {}).items():
            cats[k] = cats.get(k, 0) + v
    return cats


def mb(x):
    return f"{x / 1e6:.1f}"


def table_effects(d):
    print("| effect | passes | host ms | arch | cycles (M) | time ms | DRAM MB (read+write) | largest categories (MB) | tile memory KiB |")
    print("|---|---|---|---|---|---|---|---|---|")
    for effect in [e for e in EFFECT_PASSES if e != "tonemap+grade"]:
        for i, arch in enumerate(ARCHS):
            ps = [p for p in passes(d, arch) if belongs(p, effect)]
            if not ps:
                continue
            cats = dram(ps)
            top = ", ".join(f"{k} {mb(v)}" for k, v in sorted(cats.items(), key=lambda kv: -kv[1])[:3] if v)
            tile = max(((p.get("onchip") or {}).get("tile_memory_bytes", 0) or 0) for p in ps)
            host = f"{sum_of(ps, 'host_ms'):.0f}" if i == 0 else ""
            names = ", ".join(p["name"] for p in ps) if i == 0 else ""
            print(f"| {effect if i == 0 else ''} | {names} | {host} | {arch} | {sum_of(ps, 'cycles') / 1e6:.2f} | "
                  f"{sum_of(ps, 'time_ms'):.3f} | {mb(sum_of(ps, 'dram_read_bytes') + sum_of(ps, 'dram_write_bytes'))} | "
                  f"{top} | {tile / 1024:.0f} |")


def table_methods(dirs, effect):
    print(f"| run | arch | passes | cycles (M) | time ms | DRAM MB | largest categories (MB) | host ms |")
    print("|---|---|---|---|---|---|---|---|")
    for name, d in dirs:
        for i, arch in enumerate(ARCHS):
            ps = [p for p in passes(d, arch) if belongs(p, effect)]
            cats = dram(ps)
            top = ", ".join(f"{k} {mb(v)}" for k, v in sorted(cats.items(), key=lambda kv: -kv[1])[:3] if v)
            print(f"| {name if i == 0 else ''} | {arch} | {', '.join(p['name'] for p in ps)} | {sum_of(ps, 'cycles') / 1e6:.2f} | "
                  f"{sum_of(ps, 'time_ms'):.3f} | {mb(sum_of(ps, 'dram_read_bytes') + sum_of(ps, 'dram_write_bytes'))} | "
                  f"{top} | {sum_of(ps, 'host_ms'):.0f} |")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    ap.add_argument("--tessera", default="build/apps/tessera")
    ap.add_argument("--width", type=int, default=1920)
    ap.add_argument("--height", type=int, default=1080)
    ap.add_argument("--only", default="", help="comma-separated run names")
    a = ap.parse_args()
    names = a.only.split(",") if a.only else list(RUNS)
    os.makedirs(a.out, exist_ok=True)
    lut = os.path.join(os.path.abspath(a.out), "look.cube")
    write_look_lut(lut)
    for n in RUNS:
        RUNS[n] = (RUNS[n][0], [x.replace("{lut}", lut) for x in RUNS[n][1]])
    dirs = {n: run(a.tessera, a.out, n, RUNS[n][0], RUNS[n][1], a.width, a.height) for n in names}
    if "chain" in dirs:
        print("### The whole chain, by effect\n")
        table_effects(dirs["chain"])
        print()
    dof = [(n, dirs[n]) for n in names if n.startswith("dof-")]
    if dof:
        print("### Depth of field methods\n")
        table_methods(dof, "dof")
        print()
    gr = [(n, dirs[n]) for n in names if n.startswith("grade-")]
    if gr:
        print("### Tone map and grade: two passes or one render pass of two subpasses\n")
        table_methods(gr, "tonemap+grade")
        print()
    mbr = [(n, dirs[n]) for n in names if n.startswith("mb-") and n != "mb-none"]
    if mbr:
        print("### Motion blur methods\n")
        table_methods(mbr, "motion-blur")


if __name__ == "__main__":
    main()
