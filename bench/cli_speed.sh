#!/usr/bin/env bash
# Times the `tessera run` process itself, side by side with glref (Mesa llvmpipe), for three jobs:
#   default  the README's default job (embedded scene, forward, --camera 0, 1280x720); glref renders the
#            exported scene from the same camera (read back from config.json) with 64 lights
#   helmet   DamagedHelmet, deferred, 64 lights, 1920x1080, eye 0,0,2.2, fovy 45
#   spheres  MetalRoughSpheresNoTextures, forward, 64 lights, 1920x1080, the default camera (both frame the
#            scene's bounds from +Z)
# Rounds are interleaved (tessera, glref, tessera multi-frame, glref multi-frame) so machine noise hits both
# alike. Printed per job: medians over the rounds of
#   process wall and CPU (user+sys) seconds, one frame, tessera with --outputs default and minimal, glref
#   --frames 1; frame: tessera's steady frame (the last of --frames 3: sum of its passes' host_ms) against
#   glref's median frame (--frames 3); and the load average before and after.
# usage: bench/cli_speed.sh [TESSERA] [GLREF] [ROUNDS] [JOBS...]   (defaults: build/apps/tessera,
#        build/glref/glref, 5, "default helmet spheres"); SCENES=dir of the shared scenes.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
T=${1:-$here/build/apps/tessera} G=${2:-$here/build/glref/glref} N=${3:-5}
shift $(( $# < 3 ? $# : 3 ))
jobs=${*:-default helmet spheres}
S=${SCENES:-$here/../shared/scenes}
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT

# wall user sys of one command, in seconds
timed() { /usr/bin/time -f "%e %U %S" -o "$tmp/t" "$@" >/dev/null 2>"$tmp/err" || { cat "$tmp/err" >&2; exit 1; }; cat "$tmp/t"; }
median() { python3 -c "import sys,statistics; print(statistics.median(float(x) for x in sys.argv[1:]))" "$@"; }

for job in $jobs; do
  case $job in
    default)
      "$T" scene export --out "$tmp/default.glb" >/dev/null
      W=1280 H=720 TARGS="--camera 0" SCENE=""
      "$T" run --camera 0 --width $W --height $H --outputs minimal --out "$tmp/cam" >/dev/null
      CAM=$(python3 -c "import json,sys; c=json.load(open(sys.argv[1]))['camera']; f=lambda v: ','.join(repr(x) for x in v); print(f\"--eye {f(c['eye'])} --target {f(c['target'])} --up {f(c['up'])} --fovy {c['fovy_deg']} --near {c['near']} --far {c['far']}\")" "$tmp/cam/config.json")
      GSCENE=$tmp/default.glb ;;
    helmet)
      W=1920 H=1080 SCENE="--scene $S/DamagedHelmet/glTF-Binary/DamagedHelmet.glb"
      TARGS="--workload deferred --lights 64 --eye 0,0,2.2 --fovy 45" CAM="--eye 0,0,2.2 --fovy 45"
      GSCENE=$S/DamagedHelmet/glTF-Binary/DamagedHelmet.glb ;;
    spheres)
      W=1920 H=1080 SCENE="--scene $S/MetalRoughSpheresNoTextures/glTF-Binary/MetalRoughSpheresNoTextures.glb"
      TARGS="--workload forward --lights 64" CAM=""
      GSCENE=$S/MetalRoughSpheresNoTextures/glTF-Binary/MetalRoughSpheresNoTextures.glb ;;
    *) echo "cli_speed.sh: unknown job '$job' (default, helmet, spheres)" >&2; exit 2 ;;
  esac
  load0=$(cut -d' ' -f1-3 /proc/loadavg)
  tw=() tc=() mw=() mc=() gw=() gc=() tf=() gf=()
  for _ in $(seq "$N"); do
    read -r w u s < <(timed "$T" run $SCENE $TARGS --width $W --height $H --out "$tmp/a")
    tw+=("$w") tc+=("$(python3 -c "print($u+$s)")")
    read -r w u s < <(timed "$G" "$GSCENE" --mode time --frames 1 --lights 64 --width $W --height $H $CAM)
    gw+=("$w") gc+=("$(python3 -c "print($u+$s)")")
    read -r w u s < <(timed "$T" run $SCENE $TARGS --width $W --height $H --outputs minimal --out "$tmp/m")
    mw+=("$w") mc+=("$(python3 -c "print($u+$s)")")
    "$T" run $SCENE $TARGS --frames 3 --outputs minimal --width $W --height $H --out "$tmp/b" >/dev/null 2>&1
    tf+=("$(python3 -c "import json,sys; d=json.load(open(sys.argv[1])); print(sum(p['host_ms'] for p in d['frames'][-1]['passes']))" "$tmp/b/stats.json")")
    gf+=("$("$G" "$GSCENE" --mode time --frames 3 --lights 64 --width $W --height $H $CAM 2>/dev/null | python3 -c "import json,sys; print(json.load(sys.stdin)['median_ms'])")")
  done
  python3 - "$job" "$N" "$load0" "$(cut -d' ' -f1-3 /proc/loadavg)" \
    "$(median "${tw[@]}")" "$(median "${tc[@]}")" "$(median "${mw[@]}")" "$(median "${mc[@]}")" \
    "$(median "${gw[@]}")" "$(median "${gc[@]}")" "$(median "${tf[@]}")" "$(median "${gf[@]}")" <<'EOF'
import sys
job, n, l0, l1, tw, tc, mw, mc, gw, gc, tf, gf = sys.argv[1:4] + [sys.argv[4]] + [float(x) for x in sys.argv[5:]]
print(f"{job}: medians of {n} rounds, load average {l0} -> {l1}")
print(f"  process wall: tessera default {tw:.2f} s, minimal {mw:.2f} s, glref {gw:.2f} s; ratio {tw/gw:.2f} / {mw/gw:.2f}")
print(f"  process cpu:  tessera default {tc:.2f} s, minimal {mc:.2f} s, glref {gc:.2f} s; ratio {tc/gc:.2f} / {mc/gc:.2f}")
print(f"  steady frame: tessera {tf:.1f} ms, glref median {gf:.1f} ms; ratio {tf/gf:.2f}")
EOF
done
