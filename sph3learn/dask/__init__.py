"""Scale-out on Dask (``pip install "sph3learn[dask]"``); imports dask only when used."""
