# Glass beads (Table 3.1, sigma = 1.5 mm): the Hertz contact time tau_H ~ 8.6e-6 s is
# tau_H/tau_0 ~ 7e-4 in units of sqrt(sigma/g), i.e. k_n ~ 1e7 for tau_c = tau_H (eq. 4.2);
# restitution and friction are typical values, not from the thesis.
name: glass
spec: restitution
k_n: 1.0e7
e_n: 0.9
beta: 0.5
mu: 0.3
