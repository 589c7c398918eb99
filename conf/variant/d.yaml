# @package _global_
# figure 6.6 (d): N = 501, L = 501
scenario: {n_s: 500, n_flowing: 501, init: random_heights, name: "variant_d_N501_L501"}
