"""One BLAS thread for the ``hhv`` command, set before numpy loads (docs/cli.md).

hhv's matrices are small to medium (the mission's sets are 23 x 138), where a second
BLAS thread gains little, and threaded BLAS beside a busy core (another job on a CI
machine, a parallel test worker) runs several times slower. A user who sets any of the
variables keeps their choice. Importing hhv as a library changes nothing.
"""

import os

THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")

if not any(variable in os.environ for variable in THREAD_VARIABLES):
    os.environ.update(dict.fromkeys(THREAD_VARIABLES, "1"))
