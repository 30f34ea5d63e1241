# The nullspace head without its Sampson refinement (the ablation in MODEL_CARD.md):
#   epigraph-vo bench-pairs --pairs 40 --models magsac,ARCH/nullspace --config benchmarks/no_refinement.yaml
solver:
  refine_kernel_px: 0.0
