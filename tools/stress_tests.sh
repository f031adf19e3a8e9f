#!/usr/bin/env bash
# The tests that run on the wall clock (pytest marker `realtime`: the station's event loop,
# sockets, processes, the real-time SITL), with every core kept busy by a CPU hog, round after
# round, each round in a new random order, until one round fails or all have passed.
#
#   bash tools/stress_tests.sh                        1 round (6.5-9.5 min here, 18 rounds measured)
#   bash tools/stress_tests.sh 30                     30 rounds
#   bash tools/stress_tests.sh 10 tests/gcs/test_video.py    10 rounds of these tests only
#
# Each round prints its seed; `.venv/bin/python -m pytest -p random_order
# --random-order-bucket=global --random-order-seed=SEED -m realtime` repeats that order.
# Exit 0 when every round passed, else the code of the round that failed.
set -euo pipefail
cd "$(dirname "$0")/.."
rounds="${1:-1}"
shift || true
bash tools/run.sh setup

hogs=()
stop_hogs() { [ "${#hogs[@]}" -eq 0 ] || kill "${hogs[@]}" 2>/dev/null || true; }
trap stop_hogs EXIT
for _ in $(seq "$(nproc)"); do
  .venv/bin/python -c "while True: pass" &
  hogs+=("$!")
done

export QT_QPA_PLATFORM=offscreen SDL_VIDEODRIVER=dummy SDL_AUDIODRIVER=dummy
selection=("$@")
[ "${#selection[@]}" -gt 0 ] || selection=(-m realtime)
started=$(date +%s)
for ((k = 1; k <= rounds; k++)); do
  seed=$((RANDOM * 32768 + RANDOM))
  echo "round $k of $rounds, under ${#hogs[@]} CPU hogs: random-order seed $seed"
  code=0
  .venv/bin/python -m pytest -q -p random_order --random-order-bucket=global \
    --random-order-seed="$seed" "${selection[@]}" || code=$?
  if [ "$code" -ne 0 ]; then
    echo "round $k of $rounds FAILED (exit $code, seed $seed)"
    exit "$code"
  fi
done
echo "all $rounds rounds passed under load in $(( $(date +%s) - started )) s"
