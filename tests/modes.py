"""The named items of a unit's mode switches, read from its model description.

A mode switch (the beam's `load`, the circuit's `topology`, the road's
`profile`...) is an Integer parameter 1..n; its items are listed in the
variable's description and, for programs, in a `<Mode>` element of the
harvesting vendor annotation (docs/annotations.md). libcosim 0.0.6 and Ecos
0.7.2 do not set FMI Enumeration variables, hence the Integer.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

HARVEST_TOOL = "org.vehicle-harvesting"


def all_modes(fmu: Path) -> dict[str, dict[str, int]]:
    """{variable: {item name: value}} for every mode switch of the FMU."""
    with zipfile.ZipFile(fmu) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    return {
        m.get("variable"): {i.get("name"): int(i.get("value")) for i in m.iterfind("Item")}
        for m in root.iterfind(f"VendorAnnotations/Tool[@name='{HARVEST_TOOL}']/Harvesting/Mode")
    }


def mode_items(fmu: Path, variable: str) -> dict[str, int]:
    """{item name: value} of the mode switch `variable`; KeyError if it is none."""
    modes = all_modes(fmu)
    if variable not in modes:
        raise KeyError(f"{fmu}: '{variable}' is not a mode switch (mode switches: {sorted(modes)})")
    return modes[variable]
