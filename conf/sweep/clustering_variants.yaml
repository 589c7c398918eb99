# @package _global_
# The five runs of figure 6.6 (a)-(e).
sweep:
  name: clustering_variants
  description: figure 6.6 (a)-(e)
hydra:
  sweeper:
    params:
      variant: a,b,c,d,e
