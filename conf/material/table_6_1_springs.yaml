# Table 6.1 as the thesis prints it, given as springs.
name: table_6_1_springs
spec: springs
k_n: 5.0e4
eta_n: 35.68
k_t: 16666.666666666668
eta_t: 11.893333333333333
mu: 0.5
e_n: null
beta: null
