#!/usr/bin/env python3
"""Runs the lighting workloads on the default scene and DamagedHelmet at 1920x1080 with 64, 256 and 1024
lights, each costed on desktop-imr and mali-g710-like, and prints a Markdown table (docs/lighting.md).

  python3 scripts/lighting_table.py [--tessera build/apps/tessera] [--scenes ../shared/scenes] [--out /tmp/lt]
"""
import argparse
import json
import os
import subprocess
import sys
import time

VARIANTS = [
    ("forward", "forward", []),
    ("deferred full-screen", "deferred", []),
    ("deferred volumes", "deferred", ["lighting=volumes"]),
    ("deferred subpass", "deferred", ["merge=subpass"]),
    ("forward-plus", "forward-plus", []),
    ("clustered", "clustered", []),
]
ARCHS = ["desktop-imr", "mali-g710-like"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--tessera", default="build/apps/tessera")
    ap.add_argument("--scenes", default="../shared/scenes")
    ap.add_argument("--out", default="/tmp/lighting_table")
    ap.add_argument("--lights", default="64,256,1024")
    ap.add_argument("--width", default="1920")
    ap.add_argument("--height", default="1080")
    a = ap.parse_args()
    scenes = [("default", None)]
    helmet = os.path.join(a.scenes, "DamagedHelmet/glTF-Binary/DamagedHelmet.glb")
    if os.path.exists(helmet):
        scenes.append(("DamagedHelmet", helmet))
    else:
        print(f"scene not found, skipped: {helmet}", file=sys.stderr)
    print("| scene | lights | workload | host ms | lights/px mean | false pos. | "
          + " | ".join(f"{x} Mcycles | {x} DRAM MB" for x in ARCHS) + " |")
    print("|---|---|---|---|---|---|" + "---|---|" * len(ARCHS))
    for scene_name, path in scenes:
        for lights in a.lights.split(","):
            for label, workload, sets in VARIANTS:
                out = os.path.join(a.out, f"{scene_name}_{lights}_{label.replace(' ', '_')}")
                cmd = [a.tessera, "run", "--workload", workload, "--width", a.width, "--height", a.height,
                       "--lights", lights, "--arch", ",".join(ARCHS), "--out", out]
                if path:
                    cmd += ["--scene", path]
                for s in sets:
                    cmd += ["--set", s]
                t0 = time.time()
                r = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
                wall = time.time() - t0
                if r.returncode != 0:
                    print(f"| {scene_name} | {lights} | {label} | failed: {r.stderr.strip()} |")
                    continue
                cells = []
                host = mean = fp = None
                for arch in ARCHS:
                    st = json.load(open(os.path.join(out, arch, "stats.json")))
                    f = st["frame"]
                    host = f["host_ms"]
                    mean = f["lights_per_pixel_mean"]
                    fp = f["light_false_positive_share"]
                    cells.append(f"{f['cycles'] / 1e6:.2f} | {(f['dram_read_bytes'] + f['dram_write_bytes']) / 1e6:.1f}")
                print(f"| {scene_name} | {lights} | {label} | {host:.0f} | {mean:.2f} | {fp:.2f} | " + " | ".join(cells) + " |",
                      flush=True)
                del wall


if __name__ == "__main__":
    main()
