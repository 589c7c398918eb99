# Section 4.3.2: dilute collisional flow. L = 50.1 (50 floor disks), 50 monodisperse disks,
# sin theta = 0.45, a row at rest with random heights.
kind: slope
name: collisional_flow
n_flowing: 50
floor: bumpy
n_s: 50
sin_theta: 0.45
diameters: [1.0, 1.0]
init: random_heights
alpha: 3.5
