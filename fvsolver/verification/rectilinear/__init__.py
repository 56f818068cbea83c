"""The exact rectilinear state (N2 = 0: v = w = 0, a flat surface) on the terrain-following
grid, a verification oracle for the full solver used by the tests only (grid, solver)."""
