#!/usr/bin/env bash
# The default (portable) build against an -march=native build, side by side in one run:
# builds both (plain CMake, no ROS) into build/bench-portable and build/bench-native, then
# runs, alternating the two builds, air_hloc_matcher_bench (MatchDescriptors and bare sgemm),
# air_hloc_map_load_bench (float16 decode on first access of a memory-mapped map) and
# air_hloc_localise on a generated scene (per-stage medians, one thread). Prints Markdown.
# Usage: scripts/bench_native.sh [DATASET]   (default: a generated scene, seed 1)
# Environment: AIR_HLOC_BENCH_ROUNDS (alternations, default 3); AIR_HLOC_PORTABLE_BIN and
# AIR_HLOC_NATIVE_BIN: folders that already hold both builds' tools, benches and
# libair_hloc_core.so (then nothing is built).
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
export PATH="/usr/bin:$PATH"
OUT="$ROOT/build/bench-native-vs-portable"
ROUNDS="${AIR_HLOC_BENCH_ROUNDS:-3}"
JOBS="${AIR_HLOC_JOBS:-$(nproc)}"
mkdir -p "$OUT"
launcher=()
command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
export CCACHE_BASEDIR="${CCACHE_BASEDIR:-$(dirname "$ROOT")}"
for flavour in portable native; do
  [ -n "${AIR_HLOC_PORTABLE_BIN:-}" ] && [ -n "${AIR_HLOC_NATIVE_BIN:-}" ] && break
  native=OFF
  [ $flavour = native ] && native=ON
  cmake -S "$ROOT" -B "$ROOT/build/bench-$flavour" -DAIR_HLOC_WITH_ROS=OFF \
    -DCMAKE_BUILD_TYPE=Release -DAIR_HLOC_NATIVE=$native "${launcher[@]}" >"$OUT/cmake_$flavour.log"
  cmake --build "$ROOT/build/bench-$flavour" -j"$JOBS" --target air_hloc_matcher_bench \
    air_hloc_map_load_bench air_hloc_generate_scene air_hloc_build_map air_hloc_localise \
    >"$OUT/build_$flavour.log"
done
if [ -n "${AIR_HLOC_PORTABLE_BIN:-}" ] && [ -n "${AIR_HLOC_NATIVE_BIN:-}" ]; then
  dir_portable="$AIR_HLOC_PORTABLE_BIN" dir_native="$AIR_HLOC_NATIVE_BIN"
else
  dir_portable="$ROOT/build/bench-portable/bin" dir_native="$ROOT/build/bench-native/bin"
  grep -q -- "-march=native" "$ROOT/build/bench-native/CMakeFiles/air_hloc_core.dir/flags.make"
  ! grep -q -- "-march=native" "$ROOT/build/bench-portable/CMakeFiles/air_hloc_core.dir/flags.make"
fi
# Each build's tools with its own core library (first on the search path).
run() {
  local dir="dir_$1"
  LD_LIBRARY_PATH="${!dir}:$ROOT/build/bench-$1" "${!dir}/$2" "${@:3}"
}

DATASET="${1:-$OUT/scene}"
if [ $# -eq 0 ] && [ ! -f "$DATASET/TestSplit.txt" ]; then
  run portable air_hloc_generate_scene --out "$DATASET" --seed 1 >/dev/null
fi
MAP="$OUT/$(basename "$DATASET").map"
[ -f "$MAP" ] || run portable air_hloc_build_map --dataset "$DATASET" --out "$MAP" --quiet

for r in $(seq "$ROUNDS"); do
  for flavour in portable native; do
    run $flavour air_hloc_matcher_bench --benchmark_filter=BM_MatchDescriptors \
      --benchmark_format=json >"$OUT/matcher_${flavour}_$r.json" 2>/dev/null
    run $flavour air_hloc_localise --map "$MAP" --dataset "$DATASET" --mode air --k 10 \
      --threads 1 --out "$OUT/results_${flavour}_$r.txt" --log "$OUT/log_${flavour}_$r.csv" \
      --quiet >/dev/null
    run $flavour air_hloc_map_load_bench --repeats 5 "$MAP" >"$OUT/map_load_${flavour}_$r.txt"
  done
done
/usr/bin/python3 - "$OUT" "$ROUNDS" "$(nproc)" "$(cut -d' ' -f1-3 /proc/loadavg)" <<'EOF'
import csv, glob, json, os, re, statistics, sys
out, rounds, cores, load = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4]
flavours = ["portable", "native"]
print(f"{rounds} alternating rounds; {cores} cores, load average at the end {load}\n")
print("| matcher (1 thread, 128-d) | sgemm portable | sgemm native | MatchDescriptors portable "
      "| MatchDescriptors native | native / portable |")
print("|---|---|---|---|---|---|")
best = {}
for f in flavours:
    for path in glob.glob(f"{out}/matcher_{f}_*.json"):
        text = open(path).read()  # the bench prints its OpenBLAS line before the JSON
        for b in json.loads(text[text.index("{"):])["benchmarks"]:
            key = (f, b["name"].split("/")[1])
            s, m = best.get(key, (1e30, 1e30))
            best[key] = (min(s, b["sgemm_ms"]), min(m, b["match_ms"]))
for n in sorted({k[1] for k in best}, key=int):
    (sp, mp), (sn, mn) = best[("portable", n)], best[("native", n)]
    print(f"| {n} x {n} | {sp:.2f} ms | {sn:.2f} ms | {mp:.2f} ms | {mn:.2f} ms | {mn / mp:.2f} |")
print("\n(fastest of 40 interleaved calls per run, then of the rounds)\n")
stages = ["t_features_ms", "t_retrieval_ms", "t_matching_ms", "t_pose_ms"]
print("| localise, AIR k=10, 1 thread (median ms per query) | " +
      " | ".join(s[2:-3] for s in stages) + " | total | localised |")
print("|---|" + "---|" * (len(stages) + 2))
for f in flavours:
    rows = []
    for path in sorted(glob.glob(f"{out}/log_{f}_*.csv")):
        rows += list(csv.DictReader(open(path)))
    med = [statistics.median(float(r[s]) for r in rows) for s in stages]
    total = statistics.median(sum(float(r[s]) for s in stages) for r in rows)
    ok = sum(r["success"] in ("1", "true") for r in rows) / rounds
    print(f"| {f} | " + " | ".join(f"{m:.1f}" for m in med) + f" | {total:.1f} | {ok:.0f} |")
same = all(open(f"{out}/results_portable_{r}.txt").read() == open(f"{out}/results_native_{r}.txt").read()
           for r in range(1, rounds + 1))
print(f"\nresults files identical between the builds: {same}\n")
# map_load_bench rows: keep the mode and the load / first-access columns of each build.
print("| map load (mmap decodes float16 on access) | build | load (ms) | first access, 10 images (ms) |")
print("|---|---|---|---|")
for f in flavours:
    vals = {}
    for path in glob.glob(f"{out}/map_load_{f}_*.txt"):
        for line in open(path):
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if len(cells) > 5 and re.match(r"^\d", cells[0]):
                vals.setdefault(cells[2], []).append((float(cells[3]), float(cells[4])))
    for mode, v in sorted(vals.items()):
        print(f"| {mode} | {f} | {min(x[0] for x in v):.1f} | {min(x[1] for x in v):.2f} |")
EOF
