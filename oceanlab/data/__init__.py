"""Data: the embedded synthetic ocean, NetCDF loading, and videos/splits.

Every data source returns an *ocean* ``xarray.Dataset``:

- ``sst``: (region, time, y, x) float32, degC, NaN on land;
- ``mask``: (region, y, x) bool, True on water;
- coords ``region`` (names), ``time`` (datetime64), ``lat``/``lon`` (region, y, x).
"""
