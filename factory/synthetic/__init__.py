"""Random-goal synthetic agents (the paper's pre-training walkers): spec, crowd simulation on the
frame grid, and the posed tracks the factory renders."""
