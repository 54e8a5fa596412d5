"""Cross-checks of shearjam against other simulation codes (``crosscheck.lammps``)."""
