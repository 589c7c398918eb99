# @package _global_
# figure 6.6 (a): N = 500, L = 501
scenario: {n_s: 500, n_flowing: 500, init: random_heights, name: "variant_a_N500_L501"}
