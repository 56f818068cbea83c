#!/bin/sh
# The paper's DEM scene (cases/dem-paper) on a cluster: write the LAMMPS input with
# `fvsolver dem --script-only` (once), then run it over MPI with run_dem.sh, which continues
# from the newest restart when there is one: submit the same job again after a wall-time
# limit. Cost and decomposition: docs/dem.md ("Cost, and the paper's full scene").
#
# SLURM example (adapt the header to the cluster):
#SBATCH --job-name=fvsolver-dem-paper
#SBATCH --ntasks=128
#SBATCH --time=48:00:00
#
# needs: pip install 'fvsolver[dem]' (lmp and mpirun), or a cluster LAMMPS with GRANULAR
set -e
RANKS=${SLURM_NTASKS:-128}
OUT=${OUT:-cases/dem-paper/output}
if [ ! -f "$OUT/dem/in.model" ]; then  # the first submission writes the scene
  fvsolver dem cases/dem-paper --out "$OUT" --script-only --ranks "$RANKS"
fi
MPIRUN=${MPIRUN:-mpirun} sh "$OUT/dem/run_dem.sh"
# average the steady part only: the dumps from SETTLE steps on (default 2.5e7 steps, 5 s);
# the steadiness gate then says whether they are steady (exit 3 if not)
SETTLE=${SETTLE:-25000000}
DUMPS=$(ls "$OUT"/dem/dump/dump.*.txt | awk -F. -v s="$SETTLE" '$(NF-1) >= s')
fvsolver dem cases/dem-paper --out "$OUT" --coarse-grain $DUMPS
