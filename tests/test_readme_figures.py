"""The README's prose quotes its own measured tables, not older runs."""

from __future__ import annotations

import re
from pathlib import Path

README = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")


def upload_table() -> dict[tuple[str, str], float]:
    """(delay each way, loss each way) -> the ratio column of the Upload table."""
    rows = {}
    for line in README.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 9 and cells[2].endswith(" s") and re.fullmatch(r"[\d.]+", cells[4]):
            rows[(cells[0], cells[1])] = float(cells[4])
    return rows


def test_the_upload_ratios_in_the_text_are_the_tables():
    table = upload_table()
    assert len(table) == 4 and ("0", "0") in table
    quoted = [float(x) for x in re.findall(r"([\d.]+) times as long", README.replace("\n", " "))]
    assert quoted and all(q in table.values() for q in quoted), (quoted, table)
    zero = re.search(r"zero-latency loopback with no loss, sixteen uploads take ([\d.]+) times as long",
                     README.replace("\n", " "))
    assert zero and float(zero[1]) == table[("0", "0")]
