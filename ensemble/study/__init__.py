"""Studies: sweep files, the chunked crash-safe runner (in process or on Dask), the result
tables, run folders, export."""
