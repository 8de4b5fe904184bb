"""Fixtures shared by the missionplan tests."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def mavsdk_importers():
    """MAVSDK MissionRaw importers behind a PX4 and an ArduPilot heartbeat vehicle (see mavsdk_oracle)."""
    pytest.importorskip("mavsdk")
    from mavsdk_oracle import importer_pair

    yield from importer_pair()


@pytest.fixture(scope="session")
def planned(tmp_path_factory):
    """name -> (scenario, Plan, output folder) for each scenario of pipeline_cases, planned once."""
    from pipeline_cases import CASES

    from missionplan import plan

    out = {}
    for name, make in CASES.items():
        scenario = make()
        result = plan(scenario, quiet=True)
        folder = result.write(tmp_path_factory.mktemp("planned") / name)
        out[name] = (scenario, result, folder)
    return out


@pytest.fixture(scope="session")
def archipelago():
    """A synthetic plan of 82 islands, about 2000 detection points and 16 vehicles (see archipelago.py)."""
    from archipelago import archipelago_plan

    return archipelago_plan(radius=0.7)


@pytest.fixture(scope="session")
def dask_client():
    """A real distributed.LocalCluster started here: two worker processes of one thread each on
    127.0.0.1 (its HTTP server too, on a free port), and a client on it; both closed at the end of the session."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address="127.0.0.1:0", timeout=120) as cluster, \
            distributed.Client(cluster, timeout=120) as client:
        client.wait_for_workers(2, timeout=120)
        yield client
