"""Campaigns: grids of state points (``spec``), the result store (``store``), the sweep that
runs them locally or on Dask (``sweep``), and the demo campaign (``demo``)."""
