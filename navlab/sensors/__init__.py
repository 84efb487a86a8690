"""The sensor registry: one definition per sensor, which every part of navlab loops over.

``registry`` (which sensors exist, in order; :func:`registry.get`), ``base`` (what a definition
holds), ``context`` (the compiled boundary of a measurement model), ``files`` (their D.2 files),
``configs`` (the ini files assembled from the definitions), one module per sensor: ``imu``,
``posm``, ``depthm``, ``dvl``, ``cmps``, ``velm``, ``zupt``, ``zaru``, ``nhc``, and the state
blocks that belong to no sensor: ``current`` (the DVL's calibration blocks are in ``dvl``).
"""

from navlab.sensors.files import present_sensors, read_sensor, sensor_file_names, write_sensor
from navlab.sensors.registry import (aiding_names, aiding_sensors, bias_model, bias_models, get,
                                     imu, measurements, pseudo_measurements, register, register_block,
                                     registered, registered_block, sensor_names, state_blocks,
                                     unregister, unregister_block)

__all__ = ["present_sensors", "read_sensor", "sensor_file_names", "write_sensor", "aiding_names",
           "aiding_sensors", "bias_model", "bias_models", "get", "imu", "measurements",
           "pseudo_measurements", "register", "registered", "sensor_names", "unregister",
           "state_blocks", "register_block", "unregister_block", "registered_block"]
