"""The red cell's fitted constants (the ``red-cell`` model of :data:`tirbc.cell.params.MODELS`).

Written by ``python scripts/calibrate.py --length-curve ... --ship`` from its fit; edit by
rerunning it, not by hand (``tests/test_calibration.py`` checks that the model ships these).
"""

FIT = {
    "membrane_modulus_n_m": 4.72e-06,
    "membrane_viscosity_n_s_m": 1.57e-10,
    "bending_modulus_j": 1.8e-19,
    "area_modulus_pa": 1000.0,
    "ring_law": "fene",
    "max_strain": 1.0,
    "multiplier": 1.0,
    "base_membrane_modulus_n_m": 4.72e-06,
    "base_membrane_viscosity_n_s_m": 1.57e-10,
    "command": "none yet: the linear ring's former fit",
    "rms_length_um": None,
    "check_rms_length_um": None,
}
