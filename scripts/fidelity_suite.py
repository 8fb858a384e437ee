#!/usr/bin/env python3
"""Fast against detailed on the fidelity suite, runs only (docs/fidelity.md, "Fast against detailed").

For every frame of scripts/fidelity_figures.py's suite: `tessera run --fidelity detailed` and
`--fidelity fast` on the four presets in one process each, then one line per frame x preset with the
frame DRAM and cycle errors of fast against detailed and the three categories whose bytes moved most (as
a share of the frame's DRAM bytes). Lines over 5 % start with ***. About 25 s on the 2-core machine.

  python3 scripts/fidelity_suite.py --tessera build/apps/tessera --scenes ../shared/scenes --out /tmp/fs
"""
import argparse, importlib.util, os, shutil, subprocess, sys

here = os.path.dirname(os.path.abspath(__file__))
spec = importlib.util.spec_from_file_location("ff", os.path.join(here, "fidelity_figures.py"))
ff = importlib.util.module_from_spec(spec)
spec.loader.exec_module(ff)

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--tessera", default="build/apps/tessera")
ap.add_argument("--scenes", default=os.path.join(here, "..", "..", "shared", "scenes"))
ap.add_argument("--out", required=True)
ap.add_argument("--only", default="", help="comma-separated frame names")
a = ap.parse_args()
only = [n for n in a.only.split(",") if n]
for name, args in ff.suite(a.scenes):
    if only and name not in only:
        continue
    d = os.path.join(a.out, name)
    shutil.rmtree(d, ignore_errors=True)
    for fid in ("detailed", "fast"):
        r = subprocess.run([a.tessera, "run"] + args + ["--width", "640", "--height", "360", "--arch", ff.PRESETS,
                            "--fidelity", fid, "--out", os.path.join(d, fid)],
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        if r.returncode:
            sys.exit(r.stderr)
    for arch in ff.PRESETS.split(","):
        ref, est = ff.stats(os.path.join(d, "detailed"), arch), ff.stats(os.path.join(d, "fast"), arch)
        e = ff.errors(est, ref)
        mb = (ref["frame"]["dram_read_bytes"] + ref["frame"]["dram_write_bytes"]) / 1e6
        cats = " ".join("%s %+.2f" % (c, v) for c, v in sorted(e["category"].items(), key=lambda kv: -abs(kv[1]))[:3]
                        if abs(v) >= 0.3)
        flag = "***" if max(abs(e["cycles"]), abs(e["dram"])) > 5 else "   "
        print("%s %-34s %-16s dram %+6.2f%% cyc %+6.2f%%  (%.2f MB)  %s" % (flag, name, arch, e["dram"], e["cycles"], mb, cats),
              flush=True)
