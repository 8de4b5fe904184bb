"""Fixtures shared by the mock-vehicle tests: each module defines its own ``vehicle``."""

import pytest
from mock_gcs import Gcs


@pytest.fixture
def gcs(vehicle):
    """A pymavlink ground station talking to the module's ``vehicle``, past its first heartbeat."""
    with Gcs(vehicle.port) as g:
        assert g.wait_heartbeat() is not None
        yield g
