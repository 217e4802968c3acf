# the guide's own SB3 algorithm on the real system (no model, no planner): Table 1's
# model-free rows; one logged episode per T real steps
defaults:
  - base_model_free
  - _self_
