# Velocity Verlet (the common DEM baseline; LAMMPS nve/sphere).
name: verlet
sliding: literal
skin: 0.3
