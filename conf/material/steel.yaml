# Steel beads (Table 3.1): tau_H ~ 8.3e-6 s (eq. 3.27) -> k_n ~ 1e7 in thesis units;
# restitution and friction are typical values, not from the thesis.
name: steel
spec: restitution
k_n: 1.1e7
e_n: 0.8
beta: 0.4
mu: 0.2
