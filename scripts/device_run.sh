#!/usr/bin/env bash
# The GPU measurements of docs/gpu.md on the device machine (its Python has torch, no warp).
#
# Here, once:  bash scripts/device_run.sh --prepare   (fills the ignored .whl1-3, .whl, .gpurun, .devcache)
# Then four device runs back to back (a warm machine is given back after ~30 s idle; one carry <= 64 MiB):
#   carry [".whl1"]:                                 mkdir -p /root/wp/extra && cp .whl1/part* /root/wp/
#   carry [".whl2"]:                                 cp .whl2/part* /root/wp/
#   carry [".whlsci"]:                               cp .whlsci/*.whl /root/wp/extra/
#   carry [".whl3", ".whl", ".gpurun", ".devcache"]: TEST_S=150 BENCH_S=380 bash scripts/device_run.sh
# (.whlsci: scipy, pyyaml, click, tqdm, pytest; the device's Python may lack them.) The last one installs the wheels, runs tests/test_cuda.py (TEST_S s at most), then
# scripts/bench_gpu.py (BENCH_S s at most, BENCH_ARGS extra arguments), teeing tests.log, bench.log and
# bench.json to $OUT.
set -uo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
shared="${FIREWARP_SHARED:-$root/../shared/data}"

if [[ "${1:-}" == "--prepare" ]]; then
  set -e
  for d in .whl .whlsci .gpurun .devcache; do
    grep -qxF "/$d/" .git/info/exclude 2>/dev/null || echo "/$d/" >> .git/info/exclude
  done
  wv="$(python -c 'import warp; print(warp.__version__)')"
  [[ -f .whl3/NAME && "$(cat .whl3/NAME)" == *"$wv"* ]] || bash "$shared/../tools/warp-wheel-for-device.sh" "$wv"
  rm -rf .whl && mkdir .whl
  python -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation cp \
    --platform manylinux_2_28_x86_64 --platform manylinux_2_17_x86_64 --platform manylinux2014_x86_64 \
    -d .whl "yourdfpy==$(python -c 'import yourdfpy; print(yourdfpy.__version__)')" \
    "trimesh==$(python -c 'import trimesh; print(trimesh.__version__)')" lxml
  rm -rf .whlsci && mkdir .whlsci   # numpy stays the device's own (torch's)
  python -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation cp \
    --platform manylinux_2_28_x86_64 --platform manylinux_2_17_x86_64 --platform manylinux2014_x86_64 \
    -d .whlsci "scipy==$(python -c 'import scipy; print(scipy.__version__)')" pyyaml click tqdm \
    pytest pluggy iniconfig packaging pygments
  rm -rf .gpurun && mkdir -p .gpurun/data/mbm/problems
  cp -r "$shared/fetch" .gpurun/data/
  for s in bookshelf_small bookshelf_tall bookshelf_thin cage table_under_pick; do
    cp -r "$shared/mbm/problems/$s" .gpurun/data/mbm/problems/
  done
  python scripts/bench_gpu.py --precompile .devcache
  du -sh .whl1 .whl2 .whl3 .whl .whlsci .gpurun .devcache
  exit 0
fi

out="${OUT:-/tmp/out}"; mkdir -p "$out"
site=/tmp/site
if [[ ! -d "$site/warp" ]]; then
  cp .whl3/part* /root/wp/
  cat /root/wp/part* > "/root/wp/$(cat .whl3/NAME)"
  echo "$(cat .whl3/SHA256)  /root/wp/$(cat .whl3/NAME)" | sha256sum -c - || exit 3
  python3 -m pip install -q --no-index --no-deps --no-compile --target "$site" "/root/wp/$(cat .whl3/NAME)" \
    .whl/*.whl /root/wp/extra/*.whl
fi
# firewarp.kernels is the top-level kernels/ (pyproject's package-dir); this copy is the device's own.
[[ -e firewarp/kernels ]] || ln -s ../kernels firewarp/kernels
[[ -e firewarp/assets ]] || ln -s ../assets firewarp/assets
export PYTHONPATH="$site:$root" FIREWARP_SHARED="$root/.gpurun/data" WARP_CACHE_PATH="$root/.devcache"
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv | tee "$out/gpu.txt"
python3 -c "import warp as wp; wp.init(); print(wp.get_cuda_device_count(), 'CUDA devices')" 2>&1 | tail -2
if (( ${TEST_S:-150} > 0 )); then
  timeout "${TEST_S:-150}" python3 -m pytest -q -p no:cacheprovider tests/test_cuda.py 2>&1 | tee "$out/tests.log" | tail -25
fi
timeout "${BENCH_S:-380}" python3 scripts/bench_gpu.py --out "$out/bench.json" ${BENCH_ARGS:-} 2>&1 \
  | tee "$out/bench.log" | tail -60
