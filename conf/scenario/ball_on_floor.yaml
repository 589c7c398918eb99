# Section 4.2 / Appendix B: one disk dropped on the flat floor at impact speed v0.
kind: ball_on_floor
name: ball_on_floor
floor: flat
v0: 1.0
g: 1.0
diameters: [1.0, 1.0]
