"""compare: steady states, phi_min and Gamma_min, rescaled overlays and the report.

Works from the tables of DESIGN section 7 (``taps.csv``, ``phi.csv``,
``sweep.csv``), so it needs none of the other packages' internals.
"""

__all__ = []
