import sys
from pathlib import Path

# Test helpers (independent_search.py, fakehub.py) live next to the tests.
sys.path.insert(0, str(Path(__file__).parent))

import os
import socket

import pytest
from fakehub import SECRET, FakeHub

# The suite runs on two pytest-xdist workers (pyproject addopts): one torch / OpenMP thread each, so
# that the two never spin against each other on a 2-core machine (subprocesses inherit the setting).
if os.environ.get("PYTEST_XDIST_WORKER"):
    os.environ["OMP_NUM_THREADS"] = "1"
    os.environ["MKL_NUM_THREADS"] = "1"


@pytest.fixture
def hub(monkeypatch, tmp_path) -> FakeHub:
    real_connect = socket.socket.connect

    def no_network(sock, address):
        if sock.family in (socket.AF_INET, socket.AF_INET6):
            raise AssertionError(f"network access attempted: {address}")
        return real_connect(sock, address)

    monkeypatch.setattr(socket.socket, "connect", no_network)
    return FakeHub(tmp_path / "hf-cache").install(monkeypatch)


@pytest.fixture
def token(monkeypatch, tmp_path) -> str:
    import huggingface_hub.constants as constants

    monkeypatch.setattr(constants, "HF_TOKEN_PATH", str(tmp_path / "no-token-file"))
    monkeypatch.delenv("HUGGING_FACE_HUB_TOKEN", raising=False)
    monkeypatch.setenv("HF_TOKEN", SECRET)
    return SECRET
