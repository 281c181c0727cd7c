"""Fixtures shared by the test modules."""

import shutil
import subprocess
import time

import pytest


@pytest.fixture
def pty_pair(tmp_path):
    """Two linked ptys from socat, for python-can's serial interfaces in two processes (paths A, B)."""
    if shutil.which("socat") is None:
        pytest.skip("socat is not installed (apt-get install socat)")
    try:
        import serial  # noqa: F401
    except ImportError:
        pytest.skip("python-can's serial interface needs pyserial (pip install pyserial)")
    a, b = tmp_path / "ptyA", tmp_path / "ptyB"
    proc = subprocess.Popen(["socat", f"pty,raw,echo=0,link={a}", f"pty,raw,echo=0,link={b}"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    for _ in range(200):
        if a.exists() and b.exists():
            break
        time.sleep(0.02)
    yield a, b
    proc.terminate()
    proc.wait(timeout=10)
