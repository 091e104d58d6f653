"""Unit-free numba kernels: plain floats and arrays in, status codes out.

Nothing here validates or converts; the user layer (``hpsweep.params``,
``hpsweep.engine``) does that before calling in.
"""
