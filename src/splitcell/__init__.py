"""splitcell: DEM of sheared elongated grains in the split-bottom cell."""

__version__ = "0.1.0"
