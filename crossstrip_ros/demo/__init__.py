"""
Demonstrations of the whole stack.

The testbed (simulated drives and the three nodes in one process) and the paper's experiment
run through it.
"""
