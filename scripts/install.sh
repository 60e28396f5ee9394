#!/usr/bin/env bash
# Install vorotrack and what it needs on a fresh machine (Debian + Python):
#   bash scripts/install.sh          the package, with plots, and the LAMMPS plugin with the
#                                    pinned lammps and mpich wheels (pip install ./lammps)
#   bash scripts/install.sh --test   ... and everything the tests need: Debian's voro++-dev
#                                    (the C++ benchmarks and reference volumes), cmake/ninja,
#                                    pytest and the reference packages, and the LAMMPS plugin
#                                    with the pinned lammps and mpich wheels (pip install ./lammps)
set -euo pipefail
cd "$(dirname "$0")/.."
want_test=0
for arg in "$@"; do
  case "$arg" in
    --test) want_test=1 ;;
    *) echo "install.sh: unknown option $arg" >&2; exit 2 ;;
  esac
done
if [ "$want_test" = 1 ]; then
  if ! [ -f /usr/include/voro++/voro++.hh ]; then
    SUDO=""; [ "$(id -u)" = 0 ] || SUDO="sudo"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq voro++-dev >/dev/null
  fi
  python -m pip install --quiet ".[test]"
  # The LAMMPS plugin (fix voronoi/track) and the pinned LAMMPS and MPICH wheels.
  python -m pip install --quiet ./lammps
else
  python -m pip install --quiet ".[plots]"
  python -m pip install --quiet ./lammps
fi
