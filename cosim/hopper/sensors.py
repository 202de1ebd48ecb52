"""The hopper with sensors: the ``Sensors`` FMU put between the plant's measurement outputs and
the controller's inputs (``--sensors``).

Every connection from one of the plant's four measurement outputs to the controller is routed
through the sensors: ``plant.X -> sensors.X`` and ``sensors.measured_X -> controller.Y`` (with
the connection's own factor and offset kept on the second leg). The sensors read nothing else.
"""

from __future__ import annotations

from dataclasses import replace

from cosim.errors import SystemDescriptionError
from cosim.fmi.builtin import fmi2_name
from cosim.system.spec import ComponentSpec, ConnectionSpec, SystemSpec

__all__ = ["SENSORS_FMU", "SENSORS_INSTANCE", "MEASURED", "with_sensors", "has_sensors"]

SENSORS_FMU = "builtin:Sensors"
SENSORS_INSTANCE = "sensors"
# The plant outputs a controller measures (the Sensors FMU's inputs, in its channel order).
MEASURED = ("spring_deflection", "spring_deflection_rate", "motor_angle", "motor_velocity")


def has_sensors(system: SystemSpec) -> bool:
    """Whether ``system`` has the Sensors FMU between its plant and its controller."""
    return any(fmi2_name(c.fmu) == SENSORS_FMU for c in system.components)


def with_sensors(system: SystemSpec, plant: str = "plant", controller: str = "controller") -> SystemSpec:
    """``system`` with an ideal ``sensors`` component (:data:`SENSORS_FMU`) between ``plant``'s
    measurement outputs and ``controller``.

    Raises
    ------
    SystemDescriptionError
        When the system has no such connection to route, or a component is called ``sensors`` already.
    """
    names = [c.name for c in system.components]
    if SENSORS_INSTANCE in names:
        raise SystemDescriptionError(f"--sensors: {system.source} has a component called {SENSORS_INSTANCE!r} already")
    routed = [c for c in system.connections
              if c.source_instance == plant and c.source_variable in MEASURED and c.target_instance == controller]
    if not routed:
        raise SystemDescriptionError(f"--sensors: {system.source} connects none of {plant}'s measurements "
                                     f"({', '.join(MEASURED)}) to a {controller!r}; there is nothing to measure")
    connections, fed = [], set()
    for connection in system.connections:
        if connection not in routed:
            connections.append(connection)
            continue
        variable = connection.source_variable
        if variable not in fed:
            connections.append(ConnectionSpec(connection.source, f"{SENSORS_INSTANCE}.{variable}"))
            fed.add(variable)
        connections.append(replace(connection, source=f"{SENSORS_INSTANCE}.measured_{variable}"))
    position = names.index(plant) + 1 if plant in names else len(names)
    components = (*system.components[:position], ComponentSpec(SENSORS_INSTANCE, SENSORS_FMU), *system.components[position:])
    return replace(system, components=components, connections=tuple(connections))
