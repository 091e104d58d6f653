import numpy as np
import pytest


def pooled_rms_and_se(values: np.ndarray) -> tuple[float, float]:
    """Pooled RMS ``sqrt(mean(rms_i²))`` and its standard error across trajectories.

    Trajectories use independent noise streams, so the per-trajectory mean
    squares are i.i.d.; SE(mean square) = std/sqrt(n) and, by the delta
    method, SE(RMS) = SE(mean square) / (2 RMS).
    """
    ms = np.asarray(values, dtype=float) ** 2
    rms = float(np.sqrt(ms.mean()))
    se = float(ms.std(ddof=1) / np.sqrt(ms.size) / (2.0 * rms))
    return rms, se


@pytest.fixture
def pooled():
    return pooled_rms_and_se
