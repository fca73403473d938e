"""What can go wrong between the membranes and the lattice: the error kinds the classification
kernels count, and the text each is reported with."""

# error kinds counted by the geometry kernel
WINDOW, OPEN_BOUNDARY, OBSTACLE, CELLS_OVERLAP, WALL, LIST_FULL, FAST, LOST = range(8)
ERROR_TEXT = (
    "the cell outgrew the region sized for it (raise CouplingConfig.window_growth)",
    "the cell reached an inlet or outlet column (keep cells two nodes away from open sides)",
    "the cell overlaps an obstacle",
    "two cells overlap",
    "the membrane crossed a wall line (add a repulsive force or a larger gap)",
    "the moving-boundary list is full",
    "a membrane point moved more than one node in one step (lower the velocity or the time step)",
    "a membrane position is not finite or lies beyond 1e7 nodes (the cell model diverged)",
)
