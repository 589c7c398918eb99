# Section 6.1/6.3: the long bumpy slope. L = 1.002 n_s, N = rho L disks, eqs. 6.1-6.2.
kind: slope
name: long_slope
n_flowing: 1000
floor: bumpy
n_s: 1000
sin_theta: 0.45
diameters: [1.0, 1.0]
init: random_heights
alpha: 3.5
