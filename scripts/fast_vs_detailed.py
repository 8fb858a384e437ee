#!/usr/bin/env python3
"""Fast against detailed fidelity on the four presets (docs/arch-models.md, "Fast against detailed").

For each scene (the default scene at camera 0, DamagedHelmet), one forward frame at WxH is costed on the
four presets in one run per fidelity; the frame totals are compared (fast against detailed):
texture DRAM, attachments (load + store), index + vertex (MB, both), all DRAM and cycles. Prints a
markdown table and the wall time of each run.

usage: scripts/fast_vs_detailed.py --tessera build/apps/tessera --scenes ../shared/scenes --out /tmp/fvd \
         [--width 1920 --height 1080] [--threads 1]
"""
import argparse, json, os, subprocess, sys, time

PRESETS = ["desktop-imr", "mali-g710-like", "adreno-740-like", "apple-like"]


def run(tessera, args, out):
    t = time.time()
    subprocess.run([tessera, "run"] + args + ["--out", out], check=True, stdout=subprocess.DEVNULL)
    return time.time() - t


def frame(out, preset):
    with open(os.path.join(out, preset, "stats.json")) as f:
        return json.load(f)["frame"]


def pct(f, d):
    return "0" if f == d else f"{100.0 * (f - d) / d:+.1f} %" if d else "n/a"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--tessera", required=True)
    ap.add_argument("--scenes", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--width", type=int, default=1920)
    ap.add_argument("--height", type=int, default=1080)
    ap.add_argument("--threads", type=int, default=1)
    a = ap.parse_args()
    helmet = os.path.join(a.scenes, "DamagedHelmet/glTF-Binary/DamagedHelmet.glb")
    scenes = [("default", ["--camera", "0"]), ("DamagedHelmet", ["--scene", helmet])]
    rows = []
    for name, sargs in scenes:
        res = {}
        for fid in ("fast", "detailed"):
            out = os.path.join(a.out, f"{name}-{fid}")
            args = sargs + ["--width", str(a.width), "--height", str(a.height), "--fidelity", fid, "--arch",
                            ",".join(PRESETS), "--threads", str(a.threads)]
            wall = run(a.tessera, args, out)
            print(f"{name} {fid}: {wall:.1f} s wall", file=sys.stderr)
            res[fid] = {p: frame(out, p) for p in PRESETS}
        for p in PRESETS:
            f, d = res["fast"][p], res["detailed"][p]
            fb, db = f["dram_bytes"], d["dram_bytes"]
            att = lambda b: b["attachment_load"] + b["attachment_store"]
            iv = lambda b: (b["index"] + b["vertex"]) / 1e6
            fall, dall = f["dram_read_bytes"] + f["dram_write_bytes"], d["dram_read_bytes"] + d["dram_write_bytes"]
            rows.append(f"| {name}, {p} | {pct(fb['texture'], db['texture'])} | {pct(att(fb), att(db))} | "
                        f"{iv(fb):.2f} vs {iv(db):.2f} MB | {pct(fall, dall)} | {pct(f['cycles'], d['cycles'])} |")
    print("| scene, preset | texture DRAM | attachments (load + store) | index + vertex | all DRAM | cycles |")
    print("|---|---|---|---|---|---|")
    print("\n".join(rows))


if __name__ == "__main__":
    main()
