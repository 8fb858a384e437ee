#!/usr/bin/env python3
"""Run time against error of the ambient-occlusion effects (docs/screen-space.md).

For each scene and each AO effect at each quality setting, runs
  tessera run <scene> --workload deferred --effects E --set E.KEY=V ... --reference \
              --arch desktop-imr,mali-g710-like --width W --height H --out OUT/<scene>/<config>
and prints one markdown table: host ms of the effect's passes, modelled time (time_ms), cycles and DRAM
bytes of those passes on both architectures, and the error against ray-traced AO (PSNR, SSIM, mean
absolute and signed error) from the effect's final pass. Runs that already have their stats are reused,
so an interrupted sweep continues where it stopped.

  python3 scripts/ao_figures.py --out /tmp/ao_figures [--tessera build/apps/tessera] [--spp 256]
"""
import argparse
import json
import os
import subprocess
import sys

ARCHS = ["desktop-imr", "mali-g710-like"]

SCENES = {
    "default": ["--camera", "0"],
    # DamagedHelmet close enough to fill most of the frame (the framing of the CLI-speed issue).
    "helmet": ["--scene", "{scenes}/DamagedHelmet/glTF-Binary/DamagedHelmet.glb", "--eye", "0,0,2.2",
               "--target", "0,0,0", "--fovy", "45"],
}

CONFIGS = [
    ("ssao", {"samples": "16"}), ("ssao", {"samples": "32"}), ("ssao", {"samples": "64"}),
    ("ssao", {"samples": "16", "resolution": "half"}), ("ssao", {"samples": "32", "resolution": "half"}),
    ("ssao", {"samples": "64", "resolution": "half"}),
    # XeGTAO's presets: Low 1x2, Medium 2x2, High 3x3, Ultra 9x3 (slices x steps per side).
    ("gtao", {"slices": "1", "steps": "2"}), ("gtao", {"slices": "2", "steps": "2"}),
    ("gtao", {"slices": "3", "steps": "3"}), ("gtao", {"slices": "9", "steps": "3"}),
    ("gtao", {"slices": "2", "steps": "2", "resolution": "half"}),
    ("gtao", {"slices": "3", "steps": "3", "resolution": "half"}),
    ("hbao", {"directions": "4", "steps": "4"}), ("hbao", {"directions": "8", "steps": "4"}),
    ("hbao", {"directions": "8", "steps": "8"}), ("hbao", {"directions": "8", "steps": "4", "resolution": "half"}),
]


def config_name(effect, opts):
    return effect + "".join(f"_{k}{v}" for k, v in sorted(opts.items()))


def run(args, scene, effect, opts):
    out = os.path.join(args.out, scene, config_name(effect, opts))
    stats_paths = [os.path.join(out, a, "stats.json") for a in ARCHS]
    if not all(os.path.exists(p) for p in stats_paths):
        cmd = [args.tessera, "run"] + [a.format(scenes=args.scenes) for a in SCENES[scene]]
        cmd += ["--workload", "deferred", "--effects", effect, "--reference", "--set", f"reference.spp={args.spp}",
                "--arch", ",".join(ARCHS), "--width", str(args.width), "--height", str(args.height), "--out", out]
        for k, v in opts.items():
            cmd += ["--set", f"{effect}.{k}={v}"]
        print(" ".join(cmd), file=sys.stderr)
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    row = {"scene": scene, "effect": effect, "config": " ".join(f"{k}={v}" for k, v in opts.items())}
    for arch, path in zip(ARCHS, stats_paths):
        with open(path) as f:
            stats = json.load(f)
        passes = [p for p in stats["passes"] if p["name"] == effect or p["name"].startswith(effect + "_")]
        row["host_ms"] = sum(p["host_ms"] for p in passes)
        row[arch] = {
            "time_ms": sum(p["time_ms"] for p in passes),
            "cycles": sum(p["cycles"] for p in passes),
            "dram_mb": sum(p["dram_read_bytes"] + p["dram_write_bytes"] for p in passes) / 1e6,
        }
        for p in passes:
            if "error_vs_reference" in p:
                row["error"] = p["error_vs_reference"]
        row["reference_ms"] = stats["host_ms"].get("reference." + effect, 0.0)
    return row


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tessera", default="build/apps/tessera")
    ap.add_argument("--scenes", default=os.path.join(os.path.dirname(__file__), "..", "..", "shared", "scenes"))
    ap.add_argument("--out", required=True)
    ap.add_argument("--spp", type=int, default=256)
    ap.add_argument("--width", type=int, default=1920)
    ap.add_argument("--height", type=int, default=1080)
    ap.add_argument("--only", default="", help="comma-separated scenes (default: all)")
    args = ap.parse_args()
    scenes = args.only.split(",") if args.only else list(SCENES)
    rows = [run(args, s, e, o) for s in scenes for e, o in CONFIGS]
    print(f"| scene | effect | setting | host ms | {ARCHS[0]} time ms | {ARCHS[0]} DRAM MB | {ARCHS[1]} time ms | "
          f"{ARCHS[1]} DRAM MB | PSNR dB | SSIM | mean abs | mean signed |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        e = r.get("error", {})
        psnr = e.get("psnr_db")
        print(f"| {r['scene']} | {r['effect']} | {r['config']} | {r['host_ms']:.0f} | {r[ARCHS[0]]['time_ms']:.3f} | "
              f"{r[ARCHS[0]]['dram_mb']:.1f} | {r[ARCHS[1]]['time_ms']:.3f} | {r[ARCHS[1]]['dram_mb']:.1f} | "
              f"{psnr if psnr is None else round(psnr, 2)} | {e.get('ssim', 0):.4f} | {e.get('mean_abs', 0):.4f} | "
              f"{e.get('mean_signed', 0):+.4f} |")


if __name__ == "__main__":
    main()
