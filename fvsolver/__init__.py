"""fvsolver: steady dense granular flows in channels with a second-order mu(I) rheology.

The shallow asymptotic solution of Gadal, Johnson & Gray (section 4), and (in progress) a
full finite-volume solver of the same equations; see README.md.
"""

__version__ = "0.1.0"
