# Section 4.3.1: one disk rolling down the bumpy slope, sin theta = 0.13.
kind: slope
name: single_particle
n_flowing: 1
floor: bumpy
n_s: 20
sin_theta: 0.13
diameters: [1.0, 1.0]
init: random_heights
alpha: 0.5
