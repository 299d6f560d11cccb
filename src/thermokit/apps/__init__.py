"""Applications: pipelines that wire capabilities together (sources → stages → sinks).

- :mod:`thermokit.apps.panotherm` — the 360° thermal rig on a vehicle.
"""

__all__: list[str] = []
