"""The model, independent of any solver: rheology laws mu1(I), N1(I), N2(I) and the steady
inertial number (rheology), channel shapes (channel), the scales (3.13)-(3.18) (scales), the
second-order stress (stress) and whether laws are admissible for the full problem
(wellposed). Imports nothing else from fvsolver but errors and kernels."""
