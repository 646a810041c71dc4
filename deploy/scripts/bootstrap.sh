#!/usr/bin/env bash
# Idempotent set-up on a fresh Debian machine: system libraries, then .venv from pyproject.toml.
# Usage: deploy/scripts/bootstrap.sh [extras]   (extras default: dev,experiments,realsense,secure:
# what `make test` and `make lint` need)
set -euo pipefail
cd "$(dirname "$0")/../.."
extras="${1:-dev,experiments,realsense,secure}"
python="${PYTHON:-python3}"

# open3d links libusb-1.0 (and libgomp); on a fresh Debian, import open3d fails without them.
need_apt=()
libs="$(ldconfig -p 2>/dev/null || true)"  # not piped into grep -q: pipefail + SIGPIPE lies
grep -q 'libusb-1.0.so.0' <<<"$libs" || need_apt+=(libusb-1.0-0)
grep -q 'libgomp.so.1' <<<"$libs" || need_apt+=(libgomp1)
# Debian's python3 comes without venv/ensurepip (python3-venv); without python3 at all, both.
command -v "$python" >/dev/null 2>&1 || { need_apt+=(python3 python3-venv); python=python3; }
if command -v "$python" >/dev/null 2>&1 && [ ! -x .venv/bin/python ] \
  && ! "$python" -c 'import ensurepip, venv' 2>/dev/null; then
  need_apt+=(python3-venv)
fi
if [ ${#need_apt[@]} -gt 0 ]; then
  if [ "$(id -u)" -ne 0 ]; then
    echo "bootstrap: missing ${need_apt[*]}; run as root or: sudo apt-get install ${need_apt[*]}" >&2
    exit 1
  fi
  echo "bootstrap: apt-get install ${need_apt[*]}"
  DEBIAN_FRONTEND=noninteractive apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${need_apt[@]}"
fi

stamp=".venv/.cableplug-installed"
want="$(sha256sum pyproject.toml | cut -d' ' -f1) ${extras}"
if ! { [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ] && .venv/bin/python -c 'import service' 2>/dev/null; }; then
  [ -x .venv/bin/python ] || "$python" -m venv .venv
  .venv/bin/python -m pip install -q --upgrade pip
  .venv/bin/python -m pip install -q -e ".[${extras}]"
  echo "$want" > "$stamp"
  echo "bootstrap: .venv ready"
fi
# numba compiles the modelling kernels once into its cache (~20 s of CPU on a fresh machine,
# a few seconds to check when cached), so that no test and no service start pays it.
.venv/bin/python -c 'from service.modeling.kernels import main; main()' >/dev/null
# the same for the simulator's renderer of cluttered scenes
.venv/bin/python -c 'from sim.render_warmup import main; main()' >/dev/null
# the simulated cable's solver
.venv/bin/python -c 'from sim.rod import warm_up; warm_up()' >/dev/null
# and for perception's skeleton and branch tracing
.venv/bin/python -c 'from service.perception.skeleton import warm_up; warm_up()' >/dev/null
# and for the camera frames' depth in the sensor's units (recording, served cameras)
.venv/bin/python -c 'from schemas.depth_units import warm_up; warm_up()' >/dev/null
