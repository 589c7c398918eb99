# Section 3.3: two disks colliding without gravity (head-on when impact_parameter = 0).
kind: binary_collision
name: binary_collision
v_rel: 1.0
impact_parameter: 0.0
spin: [0.0, 0.0]
diameters: [1.0, 1.0]
