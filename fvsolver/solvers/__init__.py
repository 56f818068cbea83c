"""The numerical solvers: the full finite-volume solver (full, a package), the flat-bed
column (column), and the exact rectilinear state as a verification oracle (rectilinear)."""
