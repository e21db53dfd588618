"""Campaigns: thousands of flights on a Dask cluster, their results in Parquet, and the gains
search (``sitl campaign``, ``sitl tune``; the modules: schema, factors, runs, engine, results,
report, rerun, tune, cli)."""

__all__: list = []
