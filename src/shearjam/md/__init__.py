"""The MD core: Lees-Edwards geometry, neighbour lists, contact forces, the SLLOD integrator,
the engine state and its checkpoints, and the run driver."""
