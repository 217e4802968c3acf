# @package _global_
planner:
  compile: true
