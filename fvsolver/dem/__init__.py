"""The grain scale: the paper's DEM (Appendix A) from a case, through LAMMPS, coarse-grained
into dem.nc, and laws fitted to it (docs/dem.md; the command is fvsolver.front.dem)."""
