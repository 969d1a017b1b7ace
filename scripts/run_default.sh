#!/usr/bin/env bash
# The main job on the built-in default scene (docs/theory.md): installs what is
# missing, builds, packs the `poly` aggregate (2,000 spheres, radii 50-150 um) with
# LIGGGHTS, builds its pore network, dries it (exact mode, 1 mm boundary layer into dry air at
# 20 C) and runs the two-way coupled DEM with the capillary forces (the aggregate shrinks as
# it dries). Results in runs/default/ (or $1).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$here"
bash scripts/setup.sh
out="${1:-runs/default}"
mkdir -p "$out"
./build/poredry pack --preset poly --particles 2000 --seed 1 --out "$out/pack" --quiet
./build/poredry network "$out/pack/packing.dump" --out "$out/network.h5" --vtk "$out/vtk"
./build/poredry dry --network "$out/network.h5" --out "$out/dry" --snapshot-every 1000
# the coupled DEM on two MPI ranks where there are two cores: LIGGGHTS' steps take half as long
# (the two-way drying then parts ways from a serial run at round-off, within its own spread)
couple=(./build/poredry couple)
if [ "$(nproc)" -ge 2 ]; then
  if [ "$(id -u)" = 0 ]; then export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1; fi
  couple=(mpirun -np 2 ./build/poredry couple)
fi
"${couple[@]}" --in liggghts_inputs/couple.in --config liggghts_inputs/couple_default.toml \
  --out "$out/couple" --var pack "$out/pack"
.venv/bin/python -m poredry.plot "$out/dry" "$out/couple" --out "$out/figures"
echo
echo "[run] packing: $out/pack/summary.json and $out/pack/packing.dump"
echo "[run] network: $out/network.h5; for ParaView: $out/vtk/{pores,throats,particles}.vtp"
echo "[run] drying curve: $out/dry/drying.csv (summary $out/dry/summary.json, states $out/dry/snapshots.h5)"
echo "[run] figures: $out/figures/drying_curves.png, clusters.png, force_field_couple.png"
echo "[run] shrinkage (coupled drying curve, volumetric strain against saturation and time): $out/figures/shrinkage.png"
echo "[run] coupled DEM: $out/couple/coupling.csv, forces per event $out/couple/events.h5, ParaView $out/couple/vtk/particles_*.vtp"
