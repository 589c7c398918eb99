# @package _global_
# figure 6.6 (e): N = 501, L = 501 from a strongly inhomogeneous start (all disks in one half)
scenario: {n_s: 500, n_flowing: 501, init: inhomogeneous, name: "variant_e_N501_L501_inhomogeneous"}
