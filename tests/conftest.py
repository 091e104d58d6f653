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


@pytest.fixture
def exits_2():
    """``check(path, words, args=None)``: ``hpsweep grid PATH --out OUT`` exits 2 with one message that names the
    file and contains every word, prints no traceback and writes nothing. Returns the message."""
    from typer.testing import CliRunner

    from hpsweep.cli import app

    def check(path, words, args=None):
        out = path.parent / "out"
        result = CliRunner().invoke(app, args or ["grid", str(path), "--out", str(out)])
        assert result.exit_code == 2, result.output
        assert "Traceback" not in result.output
        message = " ".join(result.stderr.split())
        assert str(path) in message, message
        for word in words:
            assert word in message, (word, message)
        assert not out.exists()
        return message

    return check
