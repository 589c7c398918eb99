# Section 4.3.3: dense frictional flow on a flat floor. L = 10.02, 100 disks with diameters
# uniform in [0.8, 1.0], sin theta = 0.20, ten rows of ten, the top row at random heights.
kind: slope
name: frictional_flow
n_flowing: 100
floor: flat
L: 10.02
sin_theta: 0.20
diameters: [0.8, 1.0]
init: lattice
rows: 10
row_spacing: 1.1
alpha: 1.0
