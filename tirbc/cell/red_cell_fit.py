"""The red cell's fitted constants (the ``red-cell`` model of :data:`tirbc.cell.params.MODELS`).

Written by ``python scripts/calibrate.py --length-curve ... --ship`` from its fit; edit by
rerunning it, not by hand (``tests/test_calibration.py`` checks that the model ships these).
"""

FIT = {
    "membrane_modulus_n_m": 3.304e-06,
    "membrane_viscosity_n_s_m": 1.099e-10,
    "bending_modulus_j": 1.8e-19,
    "area_modulus_pa": 1000.0,
    "ring_law": "fene",
    "max_strain": 0.6,
    "multiplier": 0.7,
    "base_membrane_modulus_n_m": 4.72e-06,
    "base_membrane_viscosity_n_s_m": 1.57e-10,
    "command": "python scripts/calibrate.py --length-curve ../shared/reference/hochmuth1970_capillary_length.csv --tube-um 8.5 --check-tube-um 9.7 --workers 2 --set threads=1 --set frames=0 --set fene_max_strain=0.6 --set membrane_modulus=4.72e-6 --set membrane_viscosity=1.57e-10 --multipliers 0.5,0.6,0.7,0.85,1 --model-velocities 250,450,700,1000,1300,1600 --out /tmp/cal09 --ship",
    "rms_length_um": 1.04402,
    "check_rms_length_um": 1.67153,
}
