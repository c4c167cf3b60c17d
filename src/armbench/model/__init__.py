"""The arm: its description (:mod:`~armbench.model.robot`: DH or URDF chains with inertial
data), the URDF reader and writer, actuators (DC motors, gears, belts), the one home of each
friction, rotor and motor formula (:mod:`~armbench.model.terms`), and the built-in arms
(:mod:`armbench.model.robots`)."""
