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


#: A rig TOML that tolerates this VM's scheduling stalls (it loses the CPU for tens of ms):
#: for tests whose subject is not the watchdog.
PATIENT_IO = "[daq]\ntimeout_s = 1.0\n[supervisor]\nwatchdog_timeout_s = 5.0\n"


@pytest.fixture(scope="module")
def patient_config(tmp_path_factory):
    """Path of a rig TOML with generous I/O timeouts (see PATIENT_IO)."""
    p = tmp_path_factory.mktemp("cfg") / "patient.toml"
    p.write_text(PATIENT_IO)
    return p


@pytest.fixture(scope="module")
def shared_server():
    """One lockstep rig server for a module's tests (reset between them through its COMMAND register).

    Lockstep: the twin advances one sample per sample read after a DAC write, so the physics does not depend on
    the machine's timing; the protocol and the client's real-time loop are unchanged.
    """
    srv = ServerProcess("--lockstep")
    try:
        yield srv
    finally:
        if srv.proc.poll() is None:
            srv.stop()


@pytest.fixture
def config():
    """The shipped default rig configuration."""
    return load_rig_config()
