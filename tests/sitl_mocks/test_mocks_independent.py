"""sitl_mocks imports nothing from dispatch or missionplan, so that the two sides of the mission
protocol are two implementations that check each other (README, Mock vehicles)."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import sitl_mocks

PACKAGE = Path(sitl_mocks.__file__).resolve().parent
FORBIDDEN = ("dispatch", "missionplan")


def _forbidden(module: str) -> bool:
    return module.split(".")[0] in FORBIDDEN


def test_no_source_file_of_sitl_mocks_imports_dispatch_or_missionplan():
    """Every import statement, at any depth (also inside functions), and every import by name."""
    files = sorted(PACKAGE.rglob("*.py"))
    assert len(files) >= 15
    found = []
    for path in files:
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            names = []
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            elif isinstance(node, ast.Call) and getattr(node.func, "attr", getattr(node.func, "id", "")) in (
                    "import_module", "__import__") and node.args and isinstance(node.args[0], ast.Constant):
                names = [str(node.args[0].value)]
            found += [f"{path.name}:{node.lineno} {name}" for name in names if _forbidden(name)]
    assert found == []


def test_importing_and_running_sitl_mocks_loads_neither_package():
    """In a fresh interpreter: import every module of sitl_mocks and take an upload with a small fleet,
    then look at what Python has loaded."""
    code = r'''
import importlib, json, pkgutil, socket, sys
import sitl_mocks
for info in pkgutil.walk_packages(sitl_mocks.__path__, "sitl_mocks."):
    if info.name != "sitl_mocks.__main__":  # that one runs the command line
        importlib.import_module(info.name)
from pymavlink.dialects.v20 import common as mavlink2
from sitl_mocks import MockFleet
with MockFleet(n=2, seed=1) as fleet:
    v = fleet.vehicles[0]
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.settimeout(2.0)
    mav = mavlink2.MAVLink(None, 255, 190)
    sock.sendto(mav.mission_count_encode(v.system_id, 1, 2, 0).pack(mav), ("127.0.0.1", v.port))
    acked = False
    for _ in range(50):
        for msg in mav.parse_buffer(sock.recvfrom(65535)[0]) or []:
            if msg.get_type() in ("MISSION_REQUEST", "MISSION_REQUEST_INT"):
                item = mav.mission_item_int_encode(v.system_id, 1, msg.seq, 3, 16, 0, 1, 0, 0, 0, 0,
                                                   -353632621, 1491652374, -5.0, 0)
                sock.sendto(item.pack(mav), ("127.0.0.1", v.port))
            elif msg.get_type() == "MISSION_ACK":
                acked = msg.type == 0
        if acked:
            break
    held = len(v.mission_items())
print(json.dumps({"acked": acked, "held": held, "modules": sorted(
    m for m in sys.modules if m.split(".")[0] in ("dispatch", "missionplan"))}))
'''
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                          cwd=PACKAGE.parent)
    assert proc.returncode == 0, proc.stderr[-3000:]
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert result["acked"] and result["held"] == 2  # home and the item: the mocks really ran
    assert result["modules"] == []
