"""The one reader of a run's record.mat for the Python tests: MATLAB v7.3 is
HDF5, read here with h5py (an independent reader, as a lab script would).

load(path) -> {topic: {column: array}}, each array with the samples along
its first axis (MATLAB stores matrices column-major, so a six-column field
may come back 6 x N); 1-D columns are flat."""
import os


def _samples_first(a, n):
    import numpy as np
    a = np.asarray(a)
    if a.ndim == 2 and a.shape[0] != n and a.shape[1] == n:
        a = a.T
    if a.ndim == 2 and 1 in a.shape:
        a = a.ravel()
    return a


def load(path):
    import h5py
    import numpy as np
    if os.path.isdir(path):
        path = os.path.join(path, "record.mat")
    rec = {}
    with h5py.File(path, "r") as f:
        for g in f:
            cols = {k: np.asarray(f[g][k][()]) for k in f[g]}
            # The sample count: the longest axis of the index column (step,
            # tick or send_time_ns), which every topic has.
            index = next((cols[k] for k in ("step", "tick", "send_time_ns") if k in cols), None)
            n = max(index.shape) if index is not None and index.size else 0
            rec[g] = {k: _samples_first(v, n) for k, v in cols.items()}
    return rec


def commands(rec):
    """The actuator commands in tick order: (ticks, N x 6 strokes)."""
    import numpy as np
    tick = rec["ActuatorCommand"]["tick"].astype(np.int64)
    order = np.argsort(tick, kind="stable")
    return tick[order], rec["ActuatorCommand"]["stroke_cmd"][order]


def contiguous(indices):
    """No gap in an index column (step or tick)."""
    import numpy as np
    if len(indices) == 0:
        return True
    return bool(np.all(np.diff(np.asarray(indices).astype(np.int64)) == 1))
