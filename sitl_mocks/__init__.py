"""Mock MAVLink vehicles on loopback, for testing ground-station code without SITL.

Independent of ``missionplan`` and ``dispatch`` (pymavlink, numpy and the
standard library only), so that the uploader and the vehicles check each other.

    from sitl_mocks import MockVehicle, MockFleet, Faults
    with MockFleet(n=4, flavour="px4", faults=Faults(loss_up=0.1), seed=1) as fleet:
        fleet.vehicles[0].connection      # "udpout:127.0.0.1:PORT"
"""

from .faults import Faults
from .fleet import MockFleet
from .flavours import FENCE, MISSION, RALLY
from .vehicle import DEFAULT_HOME, MockVehicle, Stats

__all__ = ["DEFAULT_HOME", "FENCE", "MISSION", "RALLY", "Faults", "MockFleet", "MockVehicle", "Stats"]
