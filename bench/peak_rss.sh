#!/usr/bin/env bash
# Peak resident memory (ru_maxrss of the process, as GNU time's %M reports it) of the benchmarks'
# standard 1920x1080 frames, each rendered by `tessera run` in its own process (the in-process benchmarks
# cannot give it per frame: a process's peak only grows). Prints a Markdown table for docs/benchmarks.md.
#   bash bench/peak_rss.sh [build/apps/tessera] [scenes folder]
set -euo pipefail
tessera=${1:-build/apps/tessera}
scenes=${2:-../shared/scenes}
[ -x "$tessera" ] || { echo "peak_rss.sh: no tessera binary at '$tessera'" >&2; exit 2; }
[ -x /usr/bin/time ] || { echo "peak_rss.sh: needs GNU time (/usr/bin/time)" >&2; exit 2; }
helmet="$scenes/DamagedHelmet/glTF-Binary/DamagedHelmet.glb"
spheres="$scenes/MetalRoughSpheresNoTextures/glTF-Binary/MetalRoughSpheresNoTextures.glb"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
echo "| frame (1920x1080) | arch | peak RSS (MiB) | wall (s) |"
echo "|---|---|---|---|"
row() {  # label, arch, then tessera run arguments
  local label=$1 arch=$2
  shift 2
  /usr/bin/time -o "$tmp/t" -f "%M %e" "$tessera" run --width 1920 --height 1080 --arch "$arch" --out "$tmp/out" "$@" >/dev/null
  read -r kib wall < "$tmp/t"
  printf "| %s | %s | %.0f | %s |\n" "$label" "$arch" "$(echo "$kib / 1024" | bc -l)" "$wall"
}
row "forward, default scene" desktop-imr
row "forward, default scene" mali-g710-like
row "deferred, default scene, 64 lights" desktop-imr --workload deferred --lights 64
if [ -f "$helmet" ]; then
  row "forward, DamagedHelmet, 64 lights" desktop-imr --scene "$helmet" --lights 64
  row "forward, DamagedHelmet, 64 lights" mali-g710-like --scene "$helmet" --lights 64
  row "deferred, DamagedHelmet, 64 lights" desktop-imr --scene "$helmet" --lights 64 --workload deferred
  row "deferred light volumes, DamagedHelmet, 64 lights" desktop-imr --scene "$helmet" --lights 64 --workload deferred --set lighting=volumes
  row "deferred subpass, DamagedHelmet, 64 lights" mali-g710-like --scene "$helmet" --lights 64 --workload deferred --set merge=subpass
fi
if [ -f "$spheres" ]; then
  row "forward, MetalRoughSpheres, 64 lights" desktop-imr --scene "$spheres" --lights 64
fi
