# Chapter 4's hard-sphere limit: e_n = beta = 0.7, mu = 0.5 held, k_n = 2^j x 1e5 swept
# (override material.k_n); eta_n, k_t, eta_t follow from eqs. 4.1, 3.22, 3.23.
name: chapter4
spec: restitution
k_n: 1.0e5
e_n: 0.7
beta: 0.7
mu: 0.5
