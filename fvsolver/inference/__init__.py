"""Inference of I, mu1 and N2 from measured profiles (paper section 6): reading the files
(profiles), the algebra of (4.33) and (6.1) (algebra), point estimates (estimate),
uncertainties (uncertainty), plausibility checks (checks), the full-model fit (full_fit),
synthetic profiles (synthetic), the JSON record (record), outputs and figures (output), and
the ``infer`` command (command). Imports run one way: no circle."""
