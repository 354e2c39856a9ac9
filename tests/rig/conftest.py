"""Shared fixtures for the rig tests."""

import pytest

from pneutune.rig import AIRPEL, LIP_SEAL


@pytest.fixture(params=[AIRPEL, LIP_SEAL], ids=["airpel", "lip-seal"])
def preset(request):
    """Each cylinder preset in turn."""
    return request.param
