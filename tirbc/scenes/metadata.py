"""What a run's files say about themselves: the software that made them (config.json) and the unit
of every key of summary.json.

A scene declares the units of its own summary keys (``Scene.SUMMARY_UNITS``); the keys every run
writes, and the cell's constants, are declared here. "-" marks a dimensionless number, a flag or a
text.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

RUN_UNITS = {
    "scene": "- (name)",
    "status": "- (how the run ended)",
    "message": "- (text)",
    "steps": "lattice steps",
    "time_s": "s (simulated)",
    "wall_time_s": "s (wall clock, start-up included)",
    "stepping_s": "s (wall clock)",
    "stepping_without_compile_s": "s (wall clock, the first stretch at the mean pace)",
    "outputs": "- (file names)",
    "report": "- (what broke: step, node or link, quantity)",
    "resume_command": "- (command line)",
    "max_area_change": "- (largest |A/A0 - 1| of the cell's area: over every step where the scene tracks it, the impact; else over the CSV rows)",
    "numerical_error": "- (relative error of each studied observable at this resolution, from scripts/convergence.py; present only at the settings it ran at)",
    "units": "- (this table)",
}
"""Units of the keys the run loop writes into every summary.json."""

CELL_UNITS = {
    "ks_membrane_paper": "paper units (the seed's 'N')",
    "av_membrane_paper": "paper units (the seed's 'N s')",
    "ks_cytosol_paper": "paper units (the seed's 'N')",
    "av_cytosol_paper": "paper units (the seed's 'N s')",
    "model": "- (cell model)",
    "force_scale_n_per_paper": "N per paper force unit",
    "bending_modulus_j": "J",
    "area_modulus_pa": "Pa",
    "cytosol": "- (true: the 3 cytosol particles and their links)",
    "physical": "- (true: the constants are physical, not paper units)",
    "membrane_modulus_n_m": "N/m (ring tension per unit strain per unit depth, Ks / d_p)",
    "membrane_viscosity_n_s_m": "N s/m (membrane surface viscosity, Av / d_p)",
    "ring_law": "- (tension law of the ring links: linear, evans or fene)",
    "fene_max_strain": "- (largest strain of a fene ring link; null for other laws)",
}
"""Units of the cell's constants (``base.cell_summary``), in every scene's summary."""


def summary_units(summary: dict, scene_units: dict) -> dict:
    """Key -> unit for the keys of ``summary`` whose unit is declared (the run's, the cell's,
    ``scene_units``); a key without one is left out, which the tests catch."""
    known = {**RUN_UNITS, **CELL_UNITS, **scene_units}
    return {key: known[key] for key in summary if key in known} | {"units": RUN_UNITS["units"]}


ROOT = Path(__file__).resolve().parents[2]


def git_commit(root: Path = ROOT) -> str:
    """The commit of the tirbc checkout that runs, with "+modified" when its tracked files differ
    from it; "unknown" outside a git checkout or without git."""
    try:
        head = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "HEAD"],
            capture_output=True, text=True, timeout=10, check=True,
        ).stdout.strip()  # fmt: skip
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True, text=True, timeout=10, check=True,
        ).stdout.strip()  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return f"{head}+modified" if dirty else head or "unknown"


def software_versions() -> dict:
    """tirbc's commit and the versions of tirbc, Taichi and numpy that ran."""
    import numpy
    import taichi

    from tirbc import __version__

    return {
        "git_commit": git_commit(),
        "tirbc": __version__,
        "taichi": ".".join(str(v) for v in taichi.__version__),
        "numpy": numpy.__version__,
    }
