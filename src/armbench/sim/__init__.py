"""The sampled-data simulator: the loop's model, data and sample kernel
(:mod:`~armbench.sim.loop`), the plant (:mod:`~armbench.sim.plant`), sensors, events,
contact (:mod:`~armbench.sim.environment`, :mod:`~armbench.sim.force_sensor`), the scenario
and :func:`~armbench.sim.simulate.simulate`, and the result."""
