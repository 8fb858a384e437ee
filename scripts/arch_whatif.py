#!/usr/bin/env python3
"""What-if table for docs/arch-models.md: one tiler preset, one scene, each row changes one parameter
with --arch-set and reports the frame's cycles, DRAM bytes and tile figures against the preset (or, for
the rows that isolate tile memory from FPK, against "FPK off"), with the direction physics expects for
each figure and whether the row moves that way.

  scripts/arch_whatif.py BUILD/apps/tessera [--arch mali-g710-like] [--scene PATH] [--width W --height H]
"""
import argparse, json, os, subprocess, sys, tempfile

# Figures a row is judged on: frame cycles, the schedule's balanced cycles, all DRAM bytes, DRAM bytes other than texture reads, the
# polygon-list bytes (parameter_buffer), the tiles and the (primitive, tile) pairs.
FIGURES = ["cycles", "balanced", "dram", "dram_other", "polygon_lists", "tiles", "pairs"]

# name, --arch-set values, the row it is measured against, and the direction physics expects per figure:
# "+" not below the baseline, "-" not above it, "=" unchanged; a figure left out has no expectation.
# Tile memory: smaller tiles mean more tiles, more (primitive, tile) pairs and polygon-list bytes (Antochi
# et al. 2004) and more per-tile overhead. Their totals have no fixed direction: FPK's fixed-depth queue
# kills more in smaller tiles (the next layer over a pixel arrives fewer quads later) and in raster tile
# order a texture line shared by vertically adjacent tiles is reused after one row of tiles, whose texture
# footprint halves with the tile height (docs/arch-models.md, "What-if table"). The same walk moves the
# binned vertex records read back per tile (replay_binned, both fidelities): a record shared by vertically
# adjacent tiles is read again after one row of tiles, so its L2 misses fall with the tile height, and
# Mali's hierarchical tiler bins a primitive independently of the tile size (the pairs do not change).
# So neither DRAM nor "dram_other" has a fixed direction. Nor have cycles: more, smaller tiles also balance
# the cores better (schedule.imbalance falls), which can outweigh their overhead on a shader-bound pass;
# the "FPK off" rows take FPK out and judge the balanced cycles (the work a perfect balance would take,
# per-tile overhead included).
TILE_SMALLER = {"tiles": "+", "pairs": "+", "polygon_lists": "+"}
TILE_LARGER = {"tiles": "-", "pairs": "-", "polygon_lists": "-"}
ROWS = [
    ("preset", [], "preset", {f: "=" for f in FIGURES}),
    ("tile memory x0.5", ["tile.buffer_bytes=16384"], "preset", TILE_SMALLER),
    ("tile memory x2", ["tile.buffer_bytes=65536"], "preset", TILE_LARGER),
    ("L2 x0.5", ["cache.l2_bytes=1048576"], "preset", {"cycles": "+", "dram": "+", "tiles": "=", "pairs": "="}),
    ("L2 x2", ["cache.l2_bytes=4194304"], "preset", {"cycles": "-", "dram": "-", "tiles": "=", "pairs": "="}),
    ("DRAM bandwidth x0.5", ["dram.bandwidth_gbps=25.6"], "preset", {"cycles": "+", "dram": "=", "tiles": "="}),
    ("FPK off", ["hsr.mode=none"], "preset", {"cycles": "+", "dram": "+", "tiles": "=", "pairs": "="}),
    ("varyings fp16", ["geometry.varying_bytes_per_component=2"], "preset", {"cycles": "-", "dram": "-", "tiles": "="}),
    ("varyings fp32", ["geometry.varying_bytes_per_component=4"], "preset", {f: "=" for f in FIGURES}),
    ("FPK off, tile memory x0.5", ["hsr.mode=none", "tile.buffer_bytes=16384"], "FPK off", dict(TILE_SMALLER, balanced="+")),
    ("FPK off, tile memory x2", ["hsr.mode=none", "tile.buffer_bytes=65536"], "FPK off", dict(TILE_LARGER, balanced="-")),
    ("binning overlap off", ["geometry.overlaps_fragments=false"], "preset", {"cycles": "+", "dram": "=", "tiles": "="}),
]


def agrees(expect, delta):
    return {"+": delta >= 0, "-": delta <= 0, "=": delta == 0}[expect]


def run(tessera, arch, scene, w, h, sets, out, workload, options, threads):
    cmd = [tessera, "run", "--workload", workload, "--width", str(w), "--height", str(h), "--arch", arch, "--out", out,
           "--threads", str(threads)]
    for o in options:
        cmd += ["--set", o]
    cmd += ["--scene", scene] if scene else ["--camera", "0"]  # a glTF without cameras gets the framing camera
    for s in sets:
        cmd += ["--arch-set", s]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    path = os.path.join(out, arch, "stats.json")  # several architectures: one folder each
    return json.load(open(path if os.path.exists(path) else os.path.join(out, "stats.json")))["frame"]


def figures(f):
    dram = f["dram_read_bytes"] + f["dram_write_bytes"]
    return {"cycles": f["cycles"], "balanced": round((f.get("schedule") or {}).get("balanced_cycles", 0)), "dram": dram, "dram_other": dram - f["dram_bytes"]["texture"],
            "polygon_lists": f["dram_bytes"]["parameter_buffer"], "tiles": f["onchip"]["tiles"],
            "pairs": (f.get("binning") or {}).get("primitive_tile_pairs", 0), "texture": f["dram_bytes"]["texture"],
            "varyings": f["dram_bytes"]["varyings"], "fpk": f["fpk_killed"]}


def pct(v, b):
    return f"{100.0 * (v / b - 1):+.2f}%" if b else ("0" if v == 0 else "+inf")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("tessera")
    ap.add_argument("--arch", default="mali-g710-like")
    ap.add_argument("--scene", default="")
    ap.add_argument("--width", type=int, default=1280)
    ap.add_argument("--height", type=int, default=720)
    ap.add_argument("--workload", default="forward")
    ap.add_argument("--set", action="append", default=[], help="workload option KEY=VALUE (e.g. msaa=4)")
    ap.add_argument("--threads", type=int, default=0, help="worker threads (0 = all cores; results do not depend on it)")
    a = ap.parse_args()
    got = {}
    print("| what-if | against | cycles | balanced cycles | DRAM | DRAM excl. texture | texture DRAM | varyings DRAM | polygon lists | tiles | pairs "
          "| fpk killed | expected | agrees |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for i, (name, sets, against, expect) in enumerate(ROWS):
            f = figures(run(a.tessera, a.arch, a.scene, a.width, a.height, sets, os.path.join(tmp, str(i)), a.workload,
                            a.set, a.threads))
            got[name] = f
            b = got[against]
            bad = [k for k, e in expect.items() if not agrees(e, f[k] - b[k])]
            exp = " ".join(f"{k} {e}" for k, e in expect.items()) if name != "preset" else "-"
            cells = " | ".join(f"{f[k]} ({pct(f[k], b[k])})" if name != "preset" else str(f[k])
                               for k in ["cycles", "balanced", "dram", "dram_other", "texture", "varyings", "polygon_lists", "tiles",
                                         "pairs", "fpk"])
            print(f"| {name} | {against if name != 'preset' else '-'} | {cells} | {exp} | "
                  f"{'yes' if not bad else 'NO: ' + ', '.join(bad)} |")
            sys.stdout.flush()


if __name__ == "__main__":
    main()
