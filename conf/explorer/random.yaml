# π0 for every rollout: with it the planner is RSActor
kind: random
