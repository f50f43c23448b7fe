"""Vehicles and simulators behind one interface (:class:`gcs.core.vehicle.Vehicle`).

The JSBSim aircraft with its PX4-like inner loop, the coordinated-flight point mass, the
PX4 aircraft over MAVLink (:mod:`gcs.vehicle.px4`), the simulated PX4 that `gcs sitl`
serves, and the registry of vehicle kinds that the command line, the server and the
browser read (:mod:`gcs.vehicle.registry`).
"""
