# TRAJOPT by random shooting over the explorer's n shooting policies
defaults:
  - base_rs
  - _self_
