"""Fixtures of the runtime tests (helpers live in _runtime_helpers.py)."""

from __future__ import annotations

import pytest
from _runtime_helpers import ServerProcess

from pneutune.runtime.config import load_rig_config


@pytest.fixture
def server():
    """A fresh rig server (Airpel twin) for one test; stopped afterwards."""
    srv = ServerProcess()
    try:
        yield srv
    finally:
        if srv.proc.poll() is None:
            srv.stop()


@pytest.fixture(scope="module")
def shared_server():
    """One rig server for a module's tests (reset between them through its COMMAND register)."""
    srv = ServerProcess()
    try:
        yield srv
    finally:
        if srv.proc.poll() is None:
            srv.stop()


@pytest.fixture
def config():
    """The shipped default rig configuration."""
    return load_rig_config()
