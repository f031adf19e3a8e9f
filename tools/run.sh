#!/usr/bin/env bash
# One entry point for a fresh machine (Debian 12, Python 3.11, root, no display):
#   bash tools/run.sh demo   set up, then run the headless demo dive
#   bash tools/run.sh test   set up, then run the whole test suite
#   bash tools/run.sh setup  set up for the tests only (tools/stress_tests.sh calls it)
# Set-up is idempotent: Debian packages are installed only when missing, the
# virtual environment in .venv is created once and refreshed with pip.
set -euo pipefail
cd "$(dirname "$0")/.."
job="${1:-demo}"
shift || true

debian_packages=(gcc-avr avr-libc arduino-core-avr simavr libsimavr-dev avrdude
                 xvfb libxcb-icccm4 libxcb-keysyms1 libxcb-xinerama0 libxcb-cursor0
                 libgl1 libegl1 libxkbcommon0 libxkbcommon-x11-0 libfontconfig1 libdbus-1-3
                 make gcc
                 gstreamer1.0-tools gstreamer1.0-plugins-good gstreamer1.0-plugins-bad
                 gstreamer1.0-libav)  # QGroundControl's video pipeline, run by tests/video/test_stream.py
missing=()
for p in "${debian_packages[@]}"; do
  dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p")
done
if [ "${#missing[@]}" -gt 0 ]; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    echo "installing Debian packages: ${missing[*]}"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >/dev/null
  else
    echo "warning: missing Debian packages (install them as root): ${missing[*]}" >&2
  fi
fi

python="${PYTHON:-python3}"
[ -x .venv/bin/python ] || "$python" -m venv .venv
.venv/bin/python -m pip install -q --disable-pip-version-check -e '.[test]'

setup_tests() {
  # MAVProxy is a test client.  Its wheel asks for vtk, opencv and wxPython, which its console
  # never imports; --no-deps keeps those off (what it does import is already installed).
  .venv/bin/python -m pip install -q --disable-pip-version-check --no-deps "MAVProxy==1.8.75"
}

case "$job" in
  demo) exec .venv/bin/rov demo "$@" ;;  # the GCS with a display, the headless dive without
  setup) setup_tests ;;
  test)
    setup_tests
    export QT_QPA_PLATFORM=offscreen SDL_VIDEODRIVER=dummy SDL_AUDIODRIVER=dummy
    # pytest exits 5 when it collected nothing; that is a failure here, like any non-zero code.
    exec .venv/bin/python -m pytest -q --durations=15 "$@" ;;
  *) echo "usage: bash tools/run.sh demo|test|setup [args]" >&2; exit 2 ;;
esac
