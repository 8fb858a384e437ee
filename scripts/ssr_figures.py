#!/usr/bin/env python3
"""Hit rate, steps per ray, cost and error of the screen-space reflection and GI effects (docs/screen-space.md).

For each scene and each setting, runs
  tessera run <scene> --workload deferred --effects E --set E.KEY=V ... --reference \
              --arch desktop-imr,mali-g710-like --width W --height H --out OUT/<scene>/<config>
and prints one markdown table: rays, hit rate and steps per ray of the tracing pass, host ms of the
effect's passes (the pyramid included), modelled time, cycles and DRAM of those passes on both
architectures, and the error against the Embree reference from the effect's final pass (PSNR and SSIM
after the tone map, relative MSE in linear HDR, energy recovered). Runs that already have their stats
are reused.

  python3 scripts/ssr_figures.py --out /tmp/ssr_figures [--tessera build/apps/tessera] [--width 960 --height 540]
"""
import argparse
import json
import os
import subprocess
import sys

ARCHS = ["desktop-imr", "mali-g710-like"]

SCENES = {
    "default": ["--camera", "0"],
    "spheres": ["--scene", "{scenes}/MetalRoughSpheresNoTextures/glTF-Binary/MetalRoughSpheresNoTextures.glb"],
}

CONFIGS = [
    ("ssr", {"tracer": "linear", "max_steps": "128"}), ("ssr", {"tracer": "linear", "max_steps": "512"}),
    ("ssr", {"tracer": "hiz", "max_steps": "32"}), ("ssr", {"tracer": "hiz", "max_steps": "64"}),
    ("ssr", {"tracer": "hiz", "max_steps": "128"}), ("ssr", {"tracer": "hiz", "max_steps": "128", "resolution": "half"}),
    ("ssr", {"tracer": "hiz", "glossy": "on", "rays": "4"}),
    ("ssgi", {"tracer": "linear", "rays": "4"}), ("ssgi", {"tracer": "hiz", "rays": "4"}),
    ("ssgi", {"tracer": "hiz", "rays": "8"}), ("ssgi", {"tracer": "hiz", "rays": "4", "resolution": "half"}),
]


def config_name(effect, opts):
    return effect + "".join(f"_{k}{v}" for k, v in sorted(opts.items()))


def run(args, scene, effect, opts):
    out = os.path.join(args.out, scene, config_name(effect, opts))
    stats_paths = [os.path.join(out, a, "stats.json") for a in ARCHS]
    if not all(os.path.exists(p) for p in stats_paths):
        cmd = [args.tessera, "run"] + [a.format(scenes=args.scenes) for a in SCENES[scene]]
        cmd += ["--workload", "deferred", "--effects", effect, "--reference",
                "--arch", ",".join(ARCHS), "--width", str(args.width), "--height", str(args.height), "--out", out]
        for k, v in opts.items():
            cmd += ["--set", f"{effect}.{k}={v}"]
        if effect == "ssgi":
            cmd += ["--set", f"ssgi.reference_spp={args.spp}"]
        print(" ".join(cmd), file=sys.stderr)
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    row = {"scene": scene, "effect": effect, "config": " ".join(f"{k}={v}" for k, v in opts.items())}
    for arch, path in zip(ARCHS, stats_paths):
        with open(path) as f:
            stats = json.load(f)
        passes = [p for p in stats["passes"] if p["name"] in ("hiz", effect) or p["name"].startswith(effect + "_")]
        trace = next(p for p in stats["passes"] if p["name"] == effect)
        row["rays"] = trace.get("rays", 0)
        row["hit_rate"] = trace.get("ray_hit_rate", 0.0)
        row["steps_per_ray"] = trace.get("ray_steps_per_ray", 0.0)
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


def fmt(v, spec):
    return "-" if v is None else format(v, spec)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tessera", default="build/apps/tessera")
    ap.add_argument("--scenes", default=os.path.join(os.path.dirname(__file__), "..", "..", "shared", "scenes"))
    ap.add_argument("--out", required=True)
    ap.add_argument("--spp", type=int, default=32, help="ssgi.reference_spp (ssr's reference uses its own rays)")
    ap.add_argument("--width", type=int, default=960)
    ap.add_argument("--height", type=int, default=540)
    ap.add_argument("--only", default="", help="comma-separated scenes (default: all)")
    ap.add_argument("--configs", default="", help="comma-separated config names (e.g. ssr_max_steps512_tracerlinear)")
    args = ap.parse_args()
    scenes = args.only.split(",") if args.only else list(SCENES)
    configs = [(e, o) for e, o in CONFIGS if not args.configs or config_name(e, o) in args.configs.split(",")]
    rows = [run(args, s, e, o) for s in scenes for e, o in configs]
    print(f"| scene | effect | setting | rays | hit rate | steps/ray | host ms | {ARCHS[0]} ms | {ARCHS[0]} Mcycles | "
          f"{ARCHS[0]} DRAM MB | {ARCHS[1]} ms | {ARCHS[1]} Mcycles | {ARCHS[1]} DRAM MB | PSNR dB | SSIM | rel. MSE HDR | "
          f"energy recovered | reference ms |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        e = r.get("error", {})
        a, b = r[ARCHS[0]], r[ARCHS[1]]
        print(f"| {r['scene']} | {r['effect']} | {r['config']} | {r['rays']} | {r['hit_rate']:.3f} | {r['steps_per_ray']:.1f} | "
              f"{r['host_ms']:.0f} | {a['time_ms']:.3f} | {a['cycles'] / 1e6:.2f} | {a['dram_mb']:.1f} | {b['time_ms']:.3f} | "
              f"{b['cycles'] / 1e6:.2f} | {b['dram_mb']:.1f} | {fmt(e.get('psnr_db'), '.2f')} | {fmt(e.get('ssim'), '.4f')} | "
              f"{fmt(e.get('relative_mse_hdr'), '.4f')} | {fmt(e.get('energy_recovered'), '.3f')} | {r['reference_ms']:.0f} |")


if __name__ == "__main__":
    main()
