#!/usr/bin/env bash
# Installs every Debian package softankle needs to build, test, benchmark, plot and fuzz (clang with libFuzzer:
# Debian 12 bookworm's clang 14 and its runtime libraries, scripts/fuzz.sh).
# Safe to run twice: apt-get skips what is already installed. Needs root (or sudo).
set -euo pipefail
PACKAGES=(
  build-essential cmake ninja-build ccache pkg-config git
  libeigen3-dev libyaml-cpp-dev libcli11-dev libfmt-dev nlohmann-json3-dev
  libgtest-dev libgmock-dev googletest libbenchmark-dev
  libsodium-dev libfftw3-dev libsqlite3-dev libsqlitecpp-dev sqlite3
  libcpp-httplib-dev chromium chromium-driver python3-selenium python3-pytest
  python3-dev pybind11-dev python3-numpy python3-matplotlib python3-yaml python3-mypy
  slurm-wlm munge
  libnlopt-cxx-dev libboost-dev libceres-dev
  gnuplot-nox
  clang libclang-rt-14-dev
)
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
# npm for the console's one browser package (uPlot), unless a Node.js with its npm is installed already.
command -v npm >/dev/null 2>&1 || missing+=(npm)
if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#PACKAGES[@]} packages already installed"
else
  echo "install-deps: installing ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
# The console's browser side: uPlot from web/package-lock.json (npm ci: exactly the locked version, checked against
# the lock's integrity hash), served by the binary; nothing is fetched at run time.
root="$(cd "$(dirname "$0")/.." && pwd)"
if ! [ -f "$root/web/node_modules/uplot/dist/uPlot.iife.min.js" ]; then
  echo "install-deps: npm ci in web/ (uPlot)"
  (cd "$root/web" && npm ci --no-audit --no-fund --loglevel=error)
fi
