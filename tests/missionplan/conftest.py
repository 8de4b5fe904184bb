"""Fixtures shared by the missionplan tests."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def mavsdk_importers():
    """MAVSDK MissionRaw importers behind a PX4 and an ArduPilot heartbeat vehicle (see mavsdk_oracle)."""
    pytest.importorskip("mavsdk")
    from mavsdk_oracle import importer_pair

    yield from importer_pair()
