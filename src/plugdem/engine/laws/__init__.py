"""Contact laws as small inlined kernels, each called by the pair and the wall loops.

One module per law, its formula, units and source in the module docstring.
"""
