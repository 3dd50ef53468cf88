"""Sweeps: grids of configs x policies, run as Ray tasks, written cell by cell (docs/SWEEPS.md).

``spec`` turns a TOML spec into cells, ``engine`` runs them (Ray, or in this process when
Ray is absent and one worker is asked for), ``store`` keeps what finished so a killed
sweep resumes where it stopped, ``plot`` draws success over (r_alpha, h_alpha).
"""

from dwenv.sweep.engine import run_sweep
from dwenv.sweep.spec import Cell, SweepSpec, load_spec

__all__ = ["Cell", "SweepSpec", "load_spec", "run_sweep"]
