#!/usr/bin/env python3
"""Run time against error of the volumetric effects (docs/volumetrics.md).

For each effect and knob setting, runs
  tessera run --camera 0 --workload clustered --effects E,tonemap --set E.KEY=V ... \
              --arch desktop-imr,mali-g710-like --width W --height H --frames F --out OUT/<config>
and prints one markdown table: host ms of the effect's passes, modelled time_ms, cycles and DRAM bytes of
those passes on both architectures, march_steps, and the error of frame.png against a converged run of
the same media (raymarch and froxels: a full-resolution march with many steps and no jitter; clouds:
full resolution, many steps, no temporal accumulation): PSNR and mean absolute difference over the
8-bit sRGB display images. No numpy needed: PNGs are decoded with zlib. Runs that already have their
stats are reused, so an interrupted sweep continues where it stopped.

  python3 scripts/volume_figures.py --out /tmp/volume_figures [--tessera build/apps/tessera] [--width 480 --height 270]
"""
import argparse
import json
import math
import os
import struct
import subprocess
import sys
import time
import zlib

ARCHS = ["desktop-imr", "mali-g710-like"]

FOG_REF = ("raymarch", {"steps": "256", "shadow_steps": "32", "resolution": "full", "jitter": "off"})
CLOUD_REF = ("clouds", {"steps": "512", "light_steps": "10", "resolution": "full", "temporal": "off"})

CONFIGS = [
    ("raymarch", {"steps": "8"}), ("raymarch", {"steps": "16"}), ("raymarch", {"steps": "32"}),
    ("raymarch", {"steps": "64"}), ("raymarch", {"steps": "32", "resolution": "full"}),
    ("raymarch", {"steps": "32", "resolution": "quarter"}),
    ("froxels", {"grid": "80x45x32"}), ("froxels", {"grid": "160x90x64"}), ("froxels", {"grid": "240x135x128"}),
    ("froxels", {"grid": "160x90x64", "temporal": "off"}),
    ("clouds", {"steps": "32"}), ("clouds", {"steps": "64"}), ("clouds", {"steps": "128"}),
    ("clouds", {"steps": "64", "resolution": "half"}), ("clouds", {"steps": "64", "temporal": "off"}),
]


def png_rgb(path):
    """Decodes an 8-bit RGB or RGBA PNG (no interlace) to a flat list of channel values (RGB)."""
    data = open(path, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path
    pos, idat, w = 8, b"", 0
    while pos < len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        if kind == b"IHDR":
            w, h, depth, ctype = struct.unpack(">IIBB", body[:10])
            assert depth == 8 and ctype in (2, 6), (path, depth, ctype)
            ch = 3 if ctype == 2 else 4
        elif kind == b"IDAT":
            idat += body
        pos += 12 + n
    raw = zlib.decompress(idat)
    stride = w * ch
    out = bytearray(h * stride)
    prev = bytearray(stride)
    for y in range(h):
        f = raw[y * (stride + 1)]
        line = bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for i in range(stride):
            a = line[i - ch] if i >= ch else 0
            b = prev[i]
            c = prev[i - ch] if i >= ch else 0
            if f == 1: line[i] = (line[i] + a) & 255
            elif f == 2: line[i] = (line[i] + b) & 255
            elif f == 3: line[i] = (line[i] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[i] = (line[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        out[y * stride:(y + 1) * stride] = line
        prev = line
    if ch == 4:
        return bytes(v for i, v in enumerate(out) if i % 4 != 3)
    return bytes(out)


def errors(a, b):
    n = len(a)
    se = sum((x - y) * (x - y) for x, y in zip(a, b))
    ae = sum(abs(x - y) for x, y in zip(a, b))
    mse = se / n
    return (10 * math.log10(255 * 255 / mse) if mse > 0 else float("inf")), ae / n / 255.0


def name_of(effect, opts):
    return effect + "".join(f"_{k}-{v}" for k, v in sorted(opts.items()))


def run(args, effect, opts, frames):
    out = os.path.join(args.out, name_of(effect, opts) + f"_f{frames}")
    # Costed on several architectures: one folder per architecture, each with its stats.json.
    stats = os.path.join(out, ARCHS[-1], "stats.json")
    if not os.path.exists(stats):
        cmd = [args.tessera, "run", "--camera", "0", "--workload", "clustered", "--effects", effect + ",tonemap",
               "--arch", ",".join(ARCHS), "--width", str(args.width), "--height", str(args.height),
               "--frames", str(frames), "--out", out]
        for k, v in opts.items():
            cmd += ["--set", f"{effect}.{k}={v}"]
        t = time.time()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        print(f"  {name_of(effect, opts)}: {time.time() - t:.1f} s", file=sys.stderr)
    return out, {a: json.load(open(os.path.join(out, a, "stats.json"))) for a in ARCHS}


def effect_passes(effect):
    return {"raymarch": ["raymarch", "raymarch_composite"], "froxels": ["froxels_inject", "froxels_integrate", "froxels_apply"],
            "clouds": ["clouds", "clouds_composite", "clouds_noise"]}[effect]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    ap.add_argument("--tessera", default="build/apps/tessera")
    ap.add_argument("--width", type=int, default=480)
    ap.add_argument("--height", type=int, default=270)
    ap.add_argument("--frames", type=int, default=3)
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    refs = {}
    for key, (e, o) in (("fog", FOG_REF), ("clouds", CLOUD_REF)):
        d, _ = run(args, e, o, 1)
        refs[key] = png_rgb(os.path.join(d, "frame.png"))
    print(f"| effect | options | host ms | march_steps | " +
          " | ".join(f"{a} time_ms | {a} cycles | {a} DRAM MB" for a in ARCHS) + " | PSNR dB | mean abs |")
    print("|" + "---|" * (6 + 3 * len(ARCHS)))
    for effect, opts in CONFIGS:
        d, s = run(args, effect, opts, args.frames)
        names = effect_passes(effect)
        passes = [p for p in s[ARCHS[0]]["passes"] if p["name"] in names]
        host = sum(p.get("host_ms", 0.0) for p in passes)
        steps = sum(p.get("march_steps", 0) for p in passes)
        cols = []
        for a in ARCHS:
            ap_ = [p for p in s[a]["passes"] if p["name"] in names]
            cols += [f"{sum(p['time_ms'] for p in ap_):.3f}", f"{sum(p['cycles'] for p in ap_):.3g}",
                     f"{sum(p['dram_read_bytes'] + p['dram_write_bytes'] for p in ap_) / 1e6:.2f}"]
        ref = refs["clouds" if effect == "clouds" else "fog"]
        psnr, mae = errors(png_rgb(os.path.join(d, "frame.png")), ref)
        opt = ", ".join(f"{k}={v}" for k, v in sorted(opts.items()))
        print(f"| {effect} | {opt} | {host:.0f} | {steps} | " + " | ".join(cols) + f" | {psnr:.2f} | {mae:.4f} |")


if __name__ == "__main__":
    main()
