"""Pictures of runs: the figures (plots.py), the recorded geometry (geometry.py) and `mtaps
animate`. Imports only the ground floor and metrics (and exudyn_model.geometry), so run.py may
use it for `--plot` and `--record-geometry`."""
