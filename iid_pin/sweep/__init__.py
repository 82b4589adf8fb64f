"""Sweeps: one base problem solved over conditions × criteria on Dask, one HDF5 per case, resumable, under faults.

``study`` reads the study file into cases, ``run`` solves them (skipping those already on disk), ``progress``
prints how far it got, ``summary`` tabulates the cases' headline numbers, ``command`` is ``iid-pin sweep``;
``faults`` holds the driver's side of time limits and dying workers, ``failed`` the records of failed cases."""
