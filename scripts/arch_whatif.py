#!/usr/bin/env python3
"""What-if table for docs/arch-models.md: one tiler preset, one scene, each row changes one parameter
with --arch-set and reports the frame's cycles, DRAM bytes and tile figures against the preset.

  scripts/arch_whatif.py BUILD/apps/tessera [--arch mali-g710-like] [--scene PATH] [--width W --height H]
"""
import argparse, json, os, subprocess, sys, tempfile

# name, --arch-set values, the direction physics expects for (cycles, DRAM bytes): "+" not below the
# preset, "-" not above it, "=" unchanged, "" no expectation (the "FPK off" rows isolate tile memory).
ROWS = [
    ("preset", [], ("=", "=")),
    # Smaller tiles: more tiles, (primitive, tile) pairs and per-tile overhead.
    ("tile memory x0.5", ["tile.buffer_bytes=16384"], ("+", "+")),
    ("tile memory x2", ["tile.buffer_bytes=65536"], ("-", "-")),
    ("L2 x0.5", ["cache.l2_bytes=1048576"], ("+", "+")),
    ("L2 x2", ["cache.l2_bytes=4194304"], ("-", "-")),
    ("DRAM bandwidth x0.5", ["dram.bandwidth_gbps=25.6"], ("+", "=")),
    ("FPK off", ["hsr.mode=none"], ("+", "+")),
    ("varyings fp16", ["geometry.varying_bytes_per_component=2"], ("-", "-")),
    ("varyings fp32", ["geometry.varying_bytes_per_component=4"], ("=", "=")),
    # Isolating the tile-memory rows from FPK: compare these with "FPK off".
    ("tile memory x0.5, FPK off", ["tile.buffer_bytes=16384", "hsr.mode=none"], ("", "")),
    ("tile memory x2, FPK off", ["tile.buffer_bytes=65536", "hsr.mode=none"], ("", "")),
    ("binning overlap off", ["geometry.overlaps_fragments=false"], ("+", "=")),
]

def agrees(expect, delta):
    """Whether a relative change agrees with the expected direction ("" always does)."""
    return {"+": delta >= 0, "-": delta <= 0, "=": delta == 0, "": True}[expect]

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
    base = None
    print("| what-if | cycles | vs preset | DRAM bytes | vs preset | texture DRAM | varyings DRAM | tiles | fpk killed | expected (cycles, DRAM) | agrees |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for i, (name, sets, expect) in enumerate(ROWS):
            f = run(a.tessera, a.arch, a.scene, a.width, a.height, sets, os.path.join(tmp, str(i)), a.workload, a.set,
                    a.threads)
            dram = f["dram_read_bytes"] + f["dram_write_bytes"]
            if base is None:
                base = (f["cycles"], dram)
            dc, dd = f["cycles"] / base[0] - 1, dram / base[1] - 1
            ok = agrees(expect[0], dc) and agrees(expect[1], dd)
            print(f"| {name} | {f['cycles']} | {100.0 * dc:+.2f}% | {dram} | "
                  f"{100.0 * dd:+.2f}% | {f['dram_bytes']['texture']} | {f['dram_bytes']['varyings']} | "
                  f"{f['onchip']['tiles']} | {f['fpk_killed']} | {(expect[0] + ', ' + expect[1]) if expect[0] else 'against FPK off'} | {('yes' if ok else 'NO') if expect[0] else '-'} |")
            sys.stdout.flush()

if __name__ == "__main__":
    main()
