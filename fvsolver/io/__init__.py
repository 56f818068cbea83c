"""Input and output: case files (case: read, override, validate, resolve; schema: the keys
and their ranges; settings: the resolved case as typed frozen tables; toml_writer), CF
netCDF solutions (netcdf), checkpoints (restart), atomic writes (atomic), memory estimates
(resources) and the table of the variables written (variables)."""
