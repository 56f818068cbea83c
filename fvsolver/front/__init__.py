"""The front: what the commands do. The command line (cli), solving a case and writing its
files (run, compare), the files' attributes and diagnostics (attributes), the
full solver's progress (progress), messages through logging (logs), and sweeps (sweep).
Only ``fvsolver.__main__`` and ``fvsolver.api`` import it."""
