"""The keys a profile file may set in a '# key = value' line, and the length units of its
columns (no import: the command line's parser reads them)."""

FILE_KEYS = ("theta_deg", "flux_kg_s", "grain_diameter_m", "particle_density_kg_m3",
             "volume_fraction", "gravity_m_s2", "units")
UNITS = {"m": 1.0, "mm": 1e-3}
