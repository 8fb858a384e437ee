#!/usr/bin/env python3
"""Run time against error of Tessera's cost fidelities (docs/fidelity.md).

For a suite of frames (scenes x workloads x effects), each costed on the four presets:
  1. `tessera run --fidelity detailed --record-events F.tsev` (the reference, timed whole-process),
  2. `tessera run --fidelity fast --record-events G.tsev` (timed, with its recording),
  3. `tessera recost G.tsev --fidelity fast` (from G's fast inputs) and `tessera recost F.tsev --fidelity
     detailed` (timed),
  4. per tile-sampling rate R (--rates): `tessera recost F.tsev --arch-set model.fidelity=sampled
     --arch-set model.sampling_rate=R` (timed; the error and the reported ci95 against detailed).
Errors of frame cycles, frame DRAM bytes (total and per category) and per-pass cycles against the detailed
fidelity; a table (markdown) and the Pareto front (host time against error) as SVG and PNG. Host time is
the child process's user + sys CPU time unless --clock wall.

usage: scripts/fidelity_figures.py --tessera build/apps/tessera --scenes ../shared/scenes --out /tmp/fid \
         [--width 640 --height 360] [--reps 1] [--clock cpu|wall] [--docs docs]
"""
import argparse, json, math, os, resource, struct, subprocess, sys, time, zlib

PRESETS = "desktop-imr,mali-g710-like,adreno-740-like,apple-like"
CATEGORIES = ["vertex", "index", "varyings", "parameter_buffer", "texture", "attachment_load", "attachment_store",
              "resolve", "buffer", "depth_metadata", "compression_metadata"]


def suite(scenes):
    h = os.path.join(scenes, "DamagedHelmet/glTF-Binary/DamagedHelmet.glb")
    m = os.path.join(scenes, "MetalRoughSpheresNoTextures/glTF-Binary/MetalRoughSpheresNoTextures.glb")
    a = os.path.join(scenes, "AlphaBlendModeTest/glTF-Binary/AlphaBlendModeTest.glb")
    L = ["--lights", "16"]
    return [
        ("default-cam0-forward", ["--camera", "0"] + L),
        ("default-cam1-deferred", ["--camera", "1", "--workload", "deferred"] + L),
        ("default-cam0-deferred-merged", ["--camera", "0", "--workload", "deferred", "--set", "merge=subpass"] + L),
        ("default-cam1-forward-plus", ["--camera", "1", "--workload", "forward-plus"] + L),
        ("default-cam0-clustered-ssao-bloom", ["--camera", "0", "--workload", "clustered", "--effects", "ssao,bloom"] + L),
        ("helmet-forward", ["--scene", h] + L),
        ("helmet-deferred-gtao", ["--scene", h, "--workload", "deferred", "--effects", "gtao"] + L),
        ("spheres-deferred-merged", ["--scene", m, "--workload", "deferred", "--set", "merge=subpass"] + L),
        ("alphablend-forward-plus", ["--scene", a, "--workload", "forward-plus"] + L),
    ]


CLOCK = "cpu"  # set by --clock: "cpu" (user + sys of the child, robust to other load) or "wall"


def timed(cmd, reps):
    best = None
    for _ in range(reps):
        r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t = time.monotonic()
        r = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        dt = time.monotonic() - t
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        if CLOCK == "cpu":
            # Whole-process CPU time: on a shared machine the wall clock measures the other jobs too.
            dt = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
        if r.returncode != 0:
            sys.exit("failed (%d): %s\n%s" % (r.returncode, " ".join(cmd), r.stderr))
        best = dt if best is None else min(best, dt)
    return best


def stats(d, arch):
    with open(os.path.join(d, arch, "stats.json")) as f:
        return json.load(f)


def rel(a, b):
    return 0.0 if b == 0 and a == 0 else (a - b) / b * 100.0 if b else float("inf")


def errors(est, ref):
    fe, fr = est["frame"], ref["frame"]
    e = {"cycles": rel(fe["cycles"], fr["cycles"]),
         "dram": rel(fe["dram_read_bytes"] + fe["dram_write_bytes"], fr["dram_read_bytes"] + fr["dram_write_bytes"])}
    total = fr["dram_read_bytes"] + fr["dram_write_bytes"]
    # Per category: the difference as a share of the frame's DRAM bytes (small categories stay readable).
    e["category"] = {c: (fe["dram_bytes"][c] - fr["dram_bytes"][c]) / total * 100.0 if total else 0.0 for c in CATEGORIES}
    e["pass_max"] = max((abs(rel(p["cycles"], q["cycles"])) for p, q in zip(est["passes"], ref["passes"]) if q["cycles"] > 0),
                        default=0.0)
    return e


# ---- a small PNG plot (no plotting package on the dev machine) ----
FONT = {  # 3x5 glyphs, rows top to bottom, '#' = on
    "0": "###,#.#,#.#,#.#,###", "1": ".#.,##.,.#.,.#.,###", "2": "###,..#,###,#..,###", "3": "###,..#,###,..#,###",
    "4": "#.#,#.#,###,..#,..#", "5": "###,#..,###,..#,###", "6": "###,#..,###,#.#,###", "7": "###,..#,..#,..#,..#",
    "8": "###,#.#,###,#.#,###", "9": "###,#.#,###,..#,###", ".": "...,...,...,...,.#.", "%": "#.#,..#,.#.,#..,#.#",
    "-": "...,...,###,...,...", " ": "...,...,...,...,...", "s": ".##,#..,.#.,..#,##.", "x": "...,#.#,.#.,#.#,...",
    "a": "...,##.,..#,###,###", "c": "...,###,#..,#..,###", "d": "..#,..#,###,#.#,###", "e": "###,#.#,###,#..,###",
    "f": ".##,#..,###,#..,#..", "i": ".#.,...,.#.,.#.,.#.", "l": "#..,#..,#..,#..,###", "m": "...,###,###,#.#,#.#",
    "n": "...,##.,#.#,#.#,#.#", "o": "...,###,#.#,#.#,###", "p": "###,#.#,###,#..,#..", "r": "...,###,#..,#..,#..",
    "t": ".#.,###,.#.,.#.,.##", "u": "...,#.#,#.#,#.#,###", "h": "#..,#..,###,#.#,#.#", "k": "#..,#.#,##.,#.#,#.#",
    "y": "#.#,#.#,###,..#,###", "v": "...,#.#,#.#,#.#,.#.", "g": "###,#.#,###,..#,##.", "(": ".#.,#..,#..,#..,.#.",
    ")": ".#.,..#,..#,..#,.#.", ",": "...,...,...,.#.,#..", "/": "..#,..#,.#.,#..,#..", "+": "...,.#.,###,.#.,...",
    "w": "...,#.#,#.#,###,#.#", "b": "#..,#..,###,#.#,###", "q": "###,#.#,###,..#,..#", "z": "...,###,.#.,#..,###",
}


class Canvas:
    def __init__(self, w, h):
        self.w, self.h = w, h
        self.px = bytearray([255] * (w * h * 3))

    def dot(self, x, y, c):
        if 0 <= x < self.w and 0 <= y < self.h:
            i = (y * self.w + x) * 3
            self.px[i:i + 3] = bytes(c)

    def rect(self, x0, y0, x1, y1, c):
        for y in range(int(y0), int(y1)):
            for x in range(int(x0), int(x1)):
                self.dot(x, y, c)

    def line(self, x0, y0, x1, y1, c):
        n = int(max(abs(x1 - x0), abs(y1 - y0))) + 1
        for k in range(n + 1):
            t = k / n
            self.dot(int(round(x0 + (x1 - x0) * t)), int(round(y0 + (y1 - y0) * t)), c)

    def text(self, x, y, s, c=(0, 0, 0), scale=2):
        for ch in s.lower():
            g = FONT.get(ch, FONT[" "])
            for r, row in enumerate(g.split(",")):
                for k, b in enumerate(row):
                    if b == "#":
                        self.rect(x + k * scale, y + r * scale, x + (k + 1) * scale, y + (r + 1) * scale, c)
            x += 4 * scale

    def png(self, path):
        raw = b"".join(b"\x00" + bytes(self.px[y * self.w * 3:(y + 1) * self.w * 3]) for y in range(self.h))
        def chunk(t, d):
            return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xFFFFFFFF)
        with open(path, "wb") as f:
            f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", self.w, self.h, 8, 2, 0, 0, 0)) +
                    chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b""))


COLOURS = {"run detailed": (0, 0, 0), "run fast": (200, 40, 40), "recost detailed": (40, 90, 200),
           "recost fast": (230, 140, 0), "recost sampled": (40, 160, 60), "tiles sampled 0.05": (150, 60, 190),
           "tiles sampled 0.25": (0, 170, 170)}


def plot(points, png_path, svg_path):
    """points: [(label, host_s, error_pct)]; x log10, y linear; the Pareto front drawn through the minima."""
    W, H, L, R, T, B = 760, 460, 80, 20, 30, 70
    xs = [p[1] for p in points]
    lo, hi = math.floor(math.log10(min(xs))), math.ceil(math.log10(max(xs)))
    if hi == lo:
        hi += 1
    ymax = max(1.0, max(p[2] for p in points) * 1.15)
    X = lambda s: L + (math.log10(s) - lo) / (hi - lo) * (W - L - R)
    Y = lambda e: H - B - e / ymax * (H - T - B)
    cv = Canvas(W, H)
    svg = ['<svg xmlns="http://www.w3.org/2000/svg" width="%d" height="%d" font-family="sans-serif" font-size="12">' % (W, H),
           '<rect width="100%" height="100%" fill="white"/>']
    for d in range(lo, hi + 1):
        x = X(10 ** d)
        cv.line(x, T, x, H - B, (220, 220, 220))
        cv.text(x - 10, H - B + 8, "%g" % (10 ** d))
        svg.append('<line x1="%.1f" y1="%d" x2="%.1f" y2="%d" stroke="#ddd"/><text x="%.1f" y="%d">%g s</text>' %
                   (x, T, x, H - B, x - 10, H - B + 18, 10 ** d))
    for k in range(6):
        e = ymax * k / 5
        y = Y(e)
        cv.line(L, y, W - R, y, (220, 220, 220))
        cv.text(8, y - 5, "%.1f%%" % e)
        svg.append('<line x1="%d" y1="%.1f" x2="%d" y2="%.1f" stroke="#ddd"/><text x="8" y="%.1f">%.1f%%</text>' %
                   (L, y, W - R, y, y + 4, e))
    cv.line(L, H - B, W - R, H - B, (0, 0, 0))
    cv.line(L, T, L, H - B, (0, 0, 0))
    cv.text(L + 150, H - 30, "host %s time per frame (s, whole process)" % CLOCK)
    cv.text(L, 8, "max abs error of frame cycles and dram bytes vs detailed")
    svg.append('<text x="%d" y="%d">host %s time per frame (s, whole process, log scale)</text>' % (L + 150, H - 30, CLOCK))
    svg.append('<text x="%d" y="18">max |error| of frame cycles and DRAM bytes against the detailed fidelity</text>' % L)
    front = []
    for p in sorted(points, key=lambda p: (p[1], p[2])):
        if not front or p[2] < front[-1][2]:
            front.append(p)
    for a, b in zip(front, front[1:]):
        cv.line(X(a[1]), Y(a[2]), X(b[1]), Y(a[2]), (120, 120, 120))
        cv.line(X(b[1]), Y(a[2]), X(b[1]), Y(b[2]), (120, 120, 120))
    for label, s, e in points:
        c = COLOURS.get(label.split(":")[0], (90, 90, 90))
        x, y = X(s), Y(e)
        cv.rect(x - 3, y - 3, x + 4, y + 4, c)
        svg.append('<rect x="%.1f" y="%.1f" width="7" height="7" fill="rgb%s"/>' % (x - 3, y - 3, str(c)))
    ly = T + 6
    for label, c in COLOURS.items():
        cv.rect(W - 230, ly, W - 222, ly + 8, c)
        cv.text(W - 214, ly, label)
        svg.append('<rect x="%d" y="%d" width="8" height="8" fill="rgb%s"/><text x="%d" y="%d">%s</text>' %
                   (W - 230, ly, str(c), W - 214, ly + 8, label))
        ly += 16
    svg.append("</svg>")
    cv.png(png_path)
    with open(svg_path, "w") as f:
        f.write("\n".join(svg) + "\n")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--tessera", default="build/apps/tessera")
    ap.add_argument("--scenes", default="../shared/scenes")
    ap.add_argument("--out", default="/tmp/tessera_fidelity")
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=360)
    ap.add_argument("--reps", type=int, default=1)
    ap.add_argument("--docs", default="docs")
    ap.add_argument("--rates", default="0.05,0.25", help="tile-sampling rates to re-cost at (comma-separated)")
    ap.add_argument("--only", default="", help="comma-separated frame names of the suite to run (default: all)")
    ap.add_argument("--no-frames8", action="store_true", help="skip the 8-frame frame-sampling run")
    ap.add_argument("--clock", choices=["cpu", "wall"], default="cpu",
                    help="host time: the child's user + sys CPU time (default) or wall time")
    a = ap.parse_args()
    global CLOCK
    CLOCK = a.clock
    rates = [r for r in a.rates.split(",") if r]
    os.makedirs(a.out, exist_ok=True)
    T = a.tessera
    size = ["--width", str(a.width), "--height", str(a.height)]
    rows, points = [], []
    archs = PRESETS.split(",")
    for name, args in suite(a.scenes):
        if a.only and name not in a.only.split(","):
            continue
        d = os.path.join(a.out, name)
        ev = d + ".tsev"
        t_det = timed([T, "run"] + args + size + ["--arch", PRESETS, "--fidelity", "detailed", "--out", d + "/run_detailed",
                                                  "--record-events", ev], a.reps)
        # The fast run records too: a detailed recording has no fast inputs, so its fast recost would replay the
        # streams (exact, as slow as a detailed recost). "recost fast" is the fast recording's recost.
        ev_fast = d + ".fast.tsev"
        t_fast = timed([T, "run"] + args + size + ["--arch", PRESETS, "--fidelity", "fast", "--out", d + "/run_fast",
                                                  "--record-events", ev_fast], a.reps)
        t_rf = timed([T, "recost", ev_fast, "--arch", PRESETS, "--fidelity", "fast", "--out", d + "/recost_fast"], a.reps)
        t_rd = timed([T, "recost", ev, "--arch", PRESETS, "--fidelity", "detailed", "--out", d + "/recost_detailed"], a.reps)
        t_rs = {}
        for r in rates:
            t_rs[r] = timed([T, "recost", ev, "--arch", PRESETS, "--arch-set", "model.fidelity=sampled", "--arch-set",
                             "model.sampling_rate=" + r, "--out", d + "/recost_tiles_" + r], a.reps)
        size_b = os.path.getsize(ev)
        levels = [("run fast", "run_fast"), ("recost fast", "recost_fast"), ("recost detailed", "recost_detailed")]
        levels += [("tiles sampled " + r, "recost_tiles_" + r) for r in rates]
        for arch in archs:
            ref = stats(d + "/run_detailed", arch)
            for level, sub in levels:
                st = stats(d + "/" + sub, arch)
                e = errors(st, ref)
                if level.startswith("tiles sampled"):
                    fr = ref["frame"]
                    total = fr["dram_read_bytes"] + fr["dram_write_bytes"]
                    e["dram_ci95"] = st["frame"].get("dram_bytes_ci95", 0.0) / total * 100.0 if total else 0.0
                    e["cycles_ci95"] = st["frame"].get("cycles_ci95", 0.0) / fr["cycles"] * 100.0 if fr["cycles"] else 0.0
                    e["tiles"] = st["frame"].get("tile_sampling", {})
                rows.append((name, arch, level, e))
        worst = lambda lvl: max(max(abs(r[3]["cycles"]), abs(r[3]["dram"])) for r in rows if r[0] == name and r[2] == lvl)
        points += [("run detailed:" + name, t_det, 0.0), ("run fast:" + name, t_fast, worst("run fast")),
                   ("recost fast:" + name, t_rf, worst("recost fast")), ("recost detailed:" + name, t_rd, worst("recost detailed"))]
        points += [("tiles sampled " + r + ":" + name, t_rs[r], worst("tiles sampled " + r)) for r in rates]
        print("%-36s run detailed %.2fs  run fast %.2fs  recost fast %.2fs (x%.1f)  recost detailed %.2fs (x%.1f)  %.2f MB" %
              (name, t_det, t_fast, t_rf, t_det / t_rf, t_rd, t_det / t_rd, size_b / 1e6), flush=True)
        for r in rates:
            print("  tiles sampled %s: recost %.2fs, worst error %.3f%%" % (r, t_rs[r], worst("tiles sampled " + r)), flush=True)
        rows.append((name, None, "times", {"run_detailed": t_det, "run_fast": t_fast, "recost_fast": t_rf,
                                            "recost_detailed": t_rd, "tsev_bytes": size_b, "recost_tiles": t_rs}))
    # Frame sampling: 8 frames of the default scene, recorded once, re-costed at each level; errors of the
    # totals over frames against the detailed re-cost, host time per frame.
    if a.no_frames8:
        return finish(a, rows, points, rates)
    d = os.path.join(a.out, "frames8")
    ev = d + ".tsev"
    nf = 8
    t_det = timed([T, "run", "--camera", "0", "--lights", "16", "--frames", str(nf)] + size +
                  ["--arch", PRESETS, "--fidelity", "detailed", "--out", d + "/run_detailed", "--record-events", ev], a.reps)
    # The fast recost reads a fast recording (its fast inputs), as in the suite above.
    ev_fast = d + ".fast.tsev"
    timed([T, "run", "--camera", "0", "--lights", "16", "--frames", str(nf)] + size +
          ["--arch", PRESETS, "--fidelity", "fast", "--out", d + "/run_fast", "--record-events", ev_fast], 1)
    t = {}
    for lvl in ("detailed", "fast", "sampled"):
        t[lvl] = timed([T, "recost", ev_fast if lvl == "fast" else ev, "--arch", PRESETS, "--fidelity", lvl,
                        "--out", d + "/recost_" + lvl], a.reps)
    def totals(sub, arch):
        st = stats(d + "/" + sub, arch)
        return (sum(f["frame_counters"]["cycles"] for f in st["frames"]),
                sum(f["frame_counters"]["dram_read_bytes"] + f["frame_counters"]["dram_write_bytes"] for f in st["frames"]), st)
    worst = {"fast": 0.0, "sampled": 0.0}
    samp = []
    for arch in archs:
        c, b, _ = totals("recost_detailed", arch)
        cf, bf, _ = totals("recost_fast", arch)
        worst["fast"] = max(worst["fast"], abs(rel(cf, c)), abs(rel(bf, b)))
        s_ = stats(d + "/recost_sampled", arch)["sampling"]
        ec, eb = rel(s_["frames_cycles"], c), rel(s_["frames_dram_bytes"], b)
        worst["sampled"] = max(worst["sampled"], abs(ec), abs(eb))
        samp.append((arch, ec, s_["frames_cycles_ci95"] / c * 100, eb, s_["frames_dram_bytes_ci95"] / b * 100,
                     s_["clusters"], s_["frames_costed"]))
    points += [("run detailed:frames8", t_det / nf, 0.0), ("recost detailed:frames8", t["detailed"] / nf, 0.0),
               ("recost fast:frames8", t["fast"] / nf, worst["fast"]), ("recost sampled:frames8", t["sampled"] / nf, worst["sampled"])]
    rows.append(("frames8", None, "frame sampling", {"run_detailed": t_det, "recost": t, "per_arch": samp}))
    print("frames8: run detailed %.2fs, recost detailed %.2fs, fast %.2fs, sampled %.2fs" % (t_det, t["detailed"], t["fast"], t["sampled"]))
    for r in samp:
        print("  %s: sampled cycles %+.3f%% (ci95 %.3f%%), DRAM %+.3f%% (ci95 %.3f%%), %d clusters, %d frames costed" % r)
    finish(a, rows, points, rates)


def finish(a, rows, points, rates):
    with open(os.path.join(a.out, "fidelity.json"), "w") as f:
        json.dump(rows, f, indent=1)
    # Markdown tables.
    md = ["| frame | preset | fast: cycles | fast: DRAM | fast: worst category (share of DRAM) | fast: worst pass cycles |",
          "|---|---|---|---|---|---|"]
    for name, arch, level, e in rows:
        if level != "run fast":
            continue
        cat = max(e["category"].items(), key=lambda kv: abs(kv[1]))
        md.append("| %s | %s | %+.2f%% | %+.2f%% | %s %+.2f%% | %.1f%% |" % (name, arch, e["cycles"], e["dram"], cat[0], cat[1],
                                                                          e["pass_max"]))
    md += ["", "| frame | run detailed (s) | run fast (s) | recost fast (s) | speed-up | recost detailed (s) | speed-up | .tsev (MB) |",
           "|---|---|---|---|---|---|---|---|"]
    for name, arch, level, e in rows:
        if level == "times":
            md.append("| %s | %.2f | %.2f | %.2f | %.1fx | %.2f | %.1fx | %.2f |" % (
                name, e["run_detailed"], e["run_fast"], e["recost_fast"], e["run_detailed"] / e["recost_fast"],
                e["recost_detailed"], e["run_detailed"] / e["recost_detailed"], e["tsev_bytes"] / 1e6))
    if rates:
        md += ["", "| frame | preset | rate | tiles sampled | cycles error | cycles ci95 | DRAM error | DRAM ci95 |",
               "|---|---|---|---|---|---|---|---|"]
        for name, arch, level, e in rows:
            if level.startswith("tiles sampled"):
                t = e.get("tiles", {})
                md.append("| %s | %s | %s | %s/%s | %+.3f%% | %.3f%% | %+.3f%% | %.3f%% |" % (
                    name, arch, level.split()[-1], t.get("tiles_sampled", "-"), t.get("tiles", "-"), e["cycles"],
                    e["cycles_ci95"], e["dram"], e["dram_ci95"]))
        md += ["", "| frame | recost detailed (s) | " + " | ".join("tiles sampled %s (s)" % r for r in rates) + " |",
               "|---|---|" + "---|" * len(rates)]
        for name, arch, level, e in rows:
            if level == "times":
                md.append("| %s | %.2f | %s |" % (name, e["recost_detailed"], " | ".join("%.2f" % e["recost_tiles"][r] for r in rates)))
    exact = all(abs(e["cycles"]) == 0 and abs(e["dram"]) == 0 for _, _, l, e in rows if l == "recost detailed")
    md.append("")
    md.append("recost detailed equals run detailed exactly on every frame and preset: %s" % ("yes" if exact else "NO"))
    with open(os.path.join(a.out, "fidelity.md"), "w") as f:
        f.write("\n".join(md) + "\n")
    print("\n".join(md))
    os.makedirs(os.path.join(a.docs, "images"), exist_ok=True)
    plot(points, os.path.join(a.docs, "images", "fidelity_pareto.png"), os.path.join(a.docs, "images", "fidelity_pareto.svg"))


if __name__ == "__main__":
    main()
