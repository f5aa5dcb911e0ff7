"""The column contracts of tapbed's tables (DESIGN section 7), written once.

Every package that writes or reads one of these tables takes its columns from
here, so a new column is a one-line change in one place:

``TAPS_COLUMNS``
    A simulation's ``taps.csv`` (and a sweep's ``sweep.csv``), in order;
    extra columns may follow them.
``PHI_COLUMNS``
    A processed experiment's ``phi.csv`` (``tapbed process``, ``tapbed
    watch``), in order.
``CENTROID_COLUMNS``
    A photo's centroid file (``centroids/<run>/<image stem>.csv``).
"""

__all__ = ["CENTROID_COLUMNS", "PHI_COLUMNS", "TAPS_COLUMNS"]

TAPS_COLUMNS = ("tap", "segment", "gamma", "nu", "phi", "Sigma_xx", "Sigma_xy", "Sigma_yx",
                "Sigma_yy", "sigma_xx", "sigma_xy", "sigma_yx", "sigma_yy", "n_contacts", "z",
                "kinetic_energy", "settle_time", "settled")

PHI_COLUMNS = ("tap", "image", "gamma", "nu", "phi", "n_beads", "px_per_mm", "status", "error",
               "run", "gamma_source", "centroids", "phi_err")

CENTROID_COLUMNS = ("x_px", "y_px", "x_mm", "y_mm", "quality")
