#!/usr/bin/env bash
# Install everything poredry needs on a fresh Debian bookworm machine, idempotently:
# Debian packages for the C++ side, a venv with the Python side, then build.
# Usage: scripts/setup.sh [--no-build]
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$here"

debs=(build-essential cmake ninja-build pkg-config
      liggghts libliggghts-dev libcgal-dev libeigen3-dev libsuitesparse-dev libhypre-dev
      libopenmpi-dev openmpi-bin libhdf5-dev libtomlplusplus-dev libspdlog-dev
      libfmt-dev libcli11-dev libgtest-dev nlohmann-json3-dev
      libopenblas0-serial
      python3-venv python3-dev)
# libopenblas0-serial: Debian's BLAS alternative for UMFPACK's dense fronts (the heat
# solver's LU: 2.4x faster than the reference BLAS); serial, so that it starts no threads
# beside the MPI ranks and the solver's own

missing=()
for p in "${debs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "[setup] installing Debian packages: ${missing[*]}"
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  # --no-install-recommends: liggghts recommends ParaView and its Qt stack (platform notes)
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# Python side: Debian's python3 in a venv (the pyenv python3 on PATH has no numpy).
venv="$here/.venv"
if [ ! -x "$venv/bin/python" ]; then
  echo "[setup] creating $venv"
  /usr/bin/python3 -m venv "$venv"
fi
stamp="$venv/.poredry-deps"
req="numpy scipy h5py mpi4py matplotlib pytest pytest-xdist lizard==1.26.2"
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$req" ]; then
  "$venv/bin/pip" install -q --upgrade pip
  "$venv/bin/pip" install -q $req
  echo "$req" > "$stamp"
fi
# OpenPNM, for the network exchange tests: its own dependencies without pypardiso (which
# brings Intel MKL, about 1 GiB; OpenPNM then solves with scipy, as the tests ask it to) and
# scikit-image (imported by none of OpenPNM's modules). 45 s on this machine.
opnm_stamp="$venv/.poredry-openpnm"
opnm="openpnm==3.6.4"
opnm_deps="docrep jsonschema llvmlite matplotlib-inline networkx numba pandas pyamg rich sympy thermo tqdm transforms3d"
if [ ! -f "$opnm_stamp" ] || [ "$(cat "$opnm_stamp")" != "$opnm $opnm_deps" ]; then
  "$venv/bin/pip" install -q $opnm_deps
  "$venv/bin/pip" install -q --no-deps "$opnm"
  echo "$opnm $opnm_deps" > "$opnm_stamp"
fi
if [ -f python/pyproject.toml ]; then
  "$venv/bin/pip" install -q --no-deps -e python
fi

if [ "${1:-}" != "--no-build" ]; then
  cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
  cmake --build build -j 2
fi
