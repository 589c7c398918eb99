# Table 6.1 (and chapter 4's base point): e_n = beta = 0.7, mu = 0.5, k_n = 5e4
# -> eta_n = 35.68, k_t = k_n/3, eta_t = eta_n/3 (eqs. 4.1, 3.22, 3.23).
name: table_6_1
spec: restitution
k_n: 5.0e4
e_n: 0.7
beta: 0.7
mu: 0.5
