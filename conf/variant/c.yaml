# @package _global_
# figure 6.6 (c): N = 1000, L = 501 (rho = 2)
scenario: {n_s: 500, n_flowing: 1000, init: random_heights, name: "variant_c_N1000_L501"}
