"""Drivers: solve a built problem (warm starts, read-back), the inner/outer loops, Dask workers."""
