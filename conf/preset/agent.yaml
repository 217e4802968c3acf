# @package _global_
defaults:
  - override /explorer: heating
  - override /value: bootstrap
