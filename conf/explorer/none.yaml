# the greedy guide, no planning: the agent is MBPO(guide)
kind: none
