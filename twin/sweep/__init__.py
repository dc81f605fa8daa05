"""Parameter sweeps: a sweep file, cases run as Dask tasks, results in one Parquet table."""
