# @package _global_
# figure 6.6 (b): N = 250, L = 250.5
scenario: {n_s: 250, n_flowing: 250, init: random_heights, name: "variant_b_N250_L250.5"}
