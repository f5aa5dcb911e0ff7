"""imaging: tap photos -> subpixel bead centroids -> packing fraction in a window.

Also renders synthetic photos of any packing (`imaging.synthetic`) for tests,
sample data and virtual experiments.
"""

__all__ = []
