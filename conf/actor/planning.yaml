# TRAJOPT over the explorer's n shooting policies: RSActor (explorer=random) or Guide&Explore
defaults:
  - base_planning
  - _self_
