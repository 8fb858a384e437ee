#!/usr/bin/env python3
"""Tile size and tile-memory bytes per pixel of the subpass-merged deferred render pass for each G-buffer
normal encoding and sample count, on every tile-based preset (docs/lighting.md).

  python3 scripts/gbuffer_tiles.py [--tessera build/apps/tessera] [--out /tmp/gbuffer_tiles]
"""
import argparse
import json
import os
import subprocess

TILERS = ["mali-g710-like", "adreno-740-like", "apple-like"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--tessera", default="build/apps/tessera")
    ap.add_argument("--out", default="/tmp/gbuffer_tiles")
    a = ap.parse_args()
    print("| normals | msaa | " + " | ".join(f"{t}: tile, B/px (budget), mode" for t in TILERS) + " |")
    print("|---|---|" + "---|" * len(TILERS))
    for normals in ["xyz-rgb10a2", "oct-rgb10a2", "xyz-rgba16f"]:
        for msaa in ["1", "4"]:
            out = os.path.join(a.out, f"{normals}_{msaa}")
            subprocess.run([a.tessera, "run", "--workload", "deferred", "--set", "merge=subpass", "--set",
                            f"normals={normals}", "--set", f"msaa={msaa}", "--width", "1920", "--height", "1080",
                            "--lights", "64", "--arch", ",".join(TILERS), "--out", out],
                           check=True, stdout=subprocess.DEVNULL)
            cells = []
            for t in TILERS:
                st = json.load(open(os.path.join(out, t, "stats.json")))
                p = next(p for p in st["passes"] if p["name"] == "deferred")
                o = p["onchip"]
                cells.append(f"{o['tile_width']}x{o['tile_height']}, {o['bytes_per_pixel']} ({o['budget_bytes_per_pixel']}), "
                             f"{p.get('render_mode', '')}")
            print(f"| {normals} | {msaa} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
