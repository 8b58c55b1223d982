#!/bin/sh
# Install LAMMPS (Debian's `lammps` package: GRANULAR included, binary `lmp`, Open MPI `mpirun`)
# unless `lmp` is already on PATH. Needs root (or sudo) and apt; safe to run repeatedly.
set -eu
if command -v lmp >/dev/null 2>&1; then
    echo "lmp found: $(command -v lmp)"
else
    SUDO=""
    if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
    $SUDO apt-get update
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y lammps
fi
# The deck generator needs these styles; fail loudly if this build lacks them.
for style in granular wall/gran nve/sphere; do
    if ! lmp -h | grep -q -- "$style"; then
        echo "lmp lacks the '$style' style (GRANULAR package missing)" >&2
        exit 1
    fi
done
lmp -h | sed -n '2p'
command -v mpirun >/dev/null 2>&1 && mpirun --version | head -1 || echo "no mpirun: MPI runs unavailable"
