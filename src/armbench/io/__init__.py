"""Reading scenario files: one module per concern, lower layers only.

* :mod:`armbench.io.toml`: reading a TOML (or JSON) document, writing TOML;
* :mod:`armbench.io.references`: the ``[reference]`` kinds of scenario files, derived from
  the trajectory classes plus those the studies register;
* :mod:`armbench.io.scenarios`: a scenario document to :class:`~armbench.Scenario` objects.

The ground-floor helpers they build on live in :mod:`armbench.util`: atomic writes
(:mod:`armbench.util.atomic`), the one JSON sanitiser (:mod:`armbench.util.json`) and
checking plain data against fields (:mod:`armbench.util.schema`).
"""
