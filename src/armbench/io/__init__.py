"""Reading and writing: one module per concern, lower layers only.

* :mod:`armbench.io.atomic`: atomic file writes (a file is wholly there or not at all);
* :mod:`armbench.io.json`: :func:`~armbench.io.json.plain`, the one JSON sanitiser;
* :mod:`armbench.io.schema`: checking plain data against type hints and dataclass fields,
  with errors that name the key path;
* :mod:`armbench.io.toml`: reading a TOML (or JSON) document, writing TOML;
* :mod:`armbench.io.references`: the ``[reference]`` kinds of scenario files, derived from
  the trajectory classes plus those the studies register;
* :mod:`armbench.io.scenarios`: a scenario document to :class:`~armbench.Scenario` objects.

Only the atomic writes are imported here (the package is imported by ``armbench.result``,
below the scenario loader).
"""

from .atomic import atomic_write, atomic_write_text

__all__ = ["atomic_write", "atomic_write_text"]
