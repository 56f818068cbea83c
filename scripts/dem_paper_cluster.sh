#!/bin/sh
# The paper's DEM scene (cases/dem-paper) on a cluster: write the LAMMPS input with
# `fvsolver dem --script-only`, then run it over MPI. Cost (docs/dem.md): about 9e4 atoms
# for 1.25e8 steps of dt = 0.05 t_R, ~1.1e13 atom-steps, ~110 core-days at the 0.86 us per
# atom-step measured on one core: about 1.5 days on 128 ranks if the scaling holds.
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
fvsolver dem cases/dem-paper --out "$OUT" --script-only --ranks "$RANKS"
cd "$OUT/dem"
# LAMMPS writes restart.a / restart.b at every dump: a job stopped by its wall time resumes
# from the newer one (read_restart, then the fixes of in.setup; see docs/dem.md)
${MPIRUN:-mpirun} -n "$RANKS" ${LMP:-lmp} -in in.dem -log log.lammps
cd - >/dev/null
# average the steady part only: the dumps after SETTLE steps (default 2.5e7, 5 s)
SETTLE=${SETTLE:-25000000}
DUMPS=$(ls "$OUT"/dem/dump/dump.*.txt | awk -F. -v s="$SETTLE" '$(NF-1) >= s')
fvsolver dem cases/dem-paper --out "$OUT" --coarse-grain $DUMPS
