"""The MD core: Lees-Edwards geometry, neighbour lists, contact forces, the SLLOD integrator,
the engine state and its checkpoints, and the run driver."""

from shearjam._numba_cache import lock_cache_files

lock_cache_files()  # before any kernel of the package is compiled or loaded from the cache
