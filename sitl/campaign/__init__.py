"""Campaigns: thousands of flights on a Dask cluster, their results in Parquet, and the gains
search (``sitl campaign``, ``sitl tune``)."""
