# Section 4.3.3: dense frictional flow on a flat floor. L = 10.02, 100 disks with diameters
# uniform in [0.8, 1.0], sin theta = 0.20, ten rows of ten at rest, the top row at random heights.
# The thesis asks for "large enough spacings between rows ... so that particles do not overlap".
# Rows 4 apart: the rows fall onto the floor with the slope's pull (E ~ 6 per disk at t ~ 5) and
# land moving, so the samples flow as in figure 4.8. Rows 1.1 apart (touching, only 0.1-0.3 to
# fall) settle into a jammed pile at rest by t ~ 20-50 at every k_n tried: docs/thesis.md#figure-48-et-of-three-frictional-samples.
kind: slope
name: frictional_flow
n_flowing: 100
floor: flat
L: 10.02
sin_theta: 0.20
diameters: [0.8, 1.0]
init: lattice
rows: 10
row_spacing: 4.0
alpha: 1.0
