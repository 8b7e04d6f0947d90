"""Test-session settings.

One BLAS/OpenMP thread per process: the suite's arrays are small, and on a 2-core machine
OpenBLAS's default threading makes small products and identifications several times
slower when another process competes (measured: one PBSID identification 3 s instead of
0.25 s). Set before numpy is imported by any test module.
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
