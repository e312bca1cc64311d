"""Campaigns: parameter sweeps of a scene as Dask tasks, their results kept in a store (docs/scale_out.md)."""
