"""The shallow asymptotic solution of section 4 (solution): I0, C and r, the depth, the
contact lines, u0, p0, v1, w2 and the streamfunction, on any grid."""
