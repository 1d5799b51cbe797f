# SPDX-License-Identifier: Apache-2.0
"""The plant registry: a scenario's ``plant_type`` -> its :class:`~railslip_sim.plants.protocol.PlantEntry`.

The scenario loader, the simulator node, the experiment's plots and the suite find a plant here
and nowhere else. Adding a plant is one module (the plant, its ``PARAMETERS``, ``build_params``
and ``ENTRY``), one line below (or :func:`register_plant` from the caller's code) and one
scenario file with ``plant_type: <name>``.

A ``plant_type`` of the form ``some.module:name`` imports ``some.module`` first (it registers
itself on import, as a Gymnasium environment id ``module:Env`` does); that is how a plant that
does not ship with railslip reaches the simulator node, which runs in its own process.
"""

from __future__ import annotations

import importlib

from railslip_sim.plants import ep07_bogie, four_axle, pmsm_rig
from railslip_sim.plants.protocol import PlantEntry

PLANTS: dict[str, PlantEntry] = {}


def register_plant(entry: PlantEntry) -> PlantEntry:
    """Add ``entry`` under ``entry.name`` (again with the same entry is a no-op)."""
    known = PLANTS.get(entry.name)
    if known is not None and known is not entry:
        raise ValueError(f"plant {entry.name!r} is registered already")
    groups = {e.group: e.name for e in PLANTS.values() if e.name != entry.name}
    if entry.group in groups or entry.group in ("sensors", "motor", "plant_type"):
        raise ValueError(f"plant {entry.name!r}: parameter group {entry.group!r} is taken")
    PLANTS[entry.name] = entry
    return entry


register_plant(ep07_bogie.ENTRY)
register_plant(pmsm_rig.ENTRY)
register_plant(four_axle.ENTRY)


def plant_entry(plant_type: str) -> PlantEntry:
    """The entry of ``plant_type`` (``name`` or ``module:name``); ValueError lists the known ones."""
    module, sep, name = plant_type.rpartition(":")
    if sep:
        try:
            importlib.import_module(module)
        except ImportError as exc:
            raise ValueError(f"plant_type {plant_type!r}: cannot import {module!r}: {exc}") from None
    entry = PLANTS.get(name)
    if entry is None:
        raise ValueError(f"plant_type must be one of {', '.join(repr(n) for n in PLANTS)} "
                         f"(or module:name), got {plant_type!r}")
    return entry
