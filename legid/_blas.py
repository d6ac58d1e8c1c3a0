"""Single-threaded BLAS for the command-line tools (import before numpy).

The analysis solves many small least-squares problems; on 2 cores a multi-threaded BLAS only adds
synchronisation overhead (measured: the whole analysis of ``paper16_hang.mcap`` ran 2× slower).
A user's own setting of these variables wins.
"""

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
