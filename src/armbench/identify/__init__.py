"""Identification of an arm's dynamic parameters from its logs.

* :mod:`~armbench.identify.regressor`: the stacked joint-torque regressor (rigid body,
  rotor inertia, viscous and Coulomb friction) and the base parameters (Gautier and
  Khalil), each as a combination of standard parameters in words;
* :mod:`~armbench.identify.log`: :class:`Log`, a run's t, q, tau from Parquet or CSV;
* :mod:`~armbench.identify.estimate`: :func:`fit`, zero-phase filtered derivatives, weighted
  least squares, the covariance, the physical-consistency check;
* :mod:`~armbench.identify.excitation`: :func:`excite`, a Fourier-series excitation of
  minimal condition number (Swevers et al.), written as a scenario file;
* :mod:`~armbench.identify.uncertainty` and :mod:`~armbench.identify.files`: the result as
  an uncertainty file for ``armbench mc`` and as an output folder.

See ``docs/identification.md``.
"""

from armbench.identify.estimate import (
    Consistency,
    Identification,
    check_consistency,
    choose_cutoff,
    derivatives,
    fit,
)
from armbench.identify.excitation import Excitation, FourierTrajectory, excite, sinusoid
from armbench.identify.files import write_identification
from armbench.identify.log import Log
from armbench.identify.regressor import (
    BaseParameters,
    base_parameters,
    parameter_names,
    stacked_regressor,
    standard_parameters,
)
from armbench.identify.uncertainty import uncertainty_table, write_uncertainty

__all__ = [
    "BaseParameters",
    "Consistency",
    "Excitation",
    "FourierTrajectory",
    "Identification",
    "Log",
    "base_parameters",
    "check_consistency",
    "choose_cutoff",
    "derivatives",
    "excite",
    "fit",
    "parameter_names",
    "sinusoid",
    "stacked_regressor",
    "standard_parameters",
    "uncertainty_table",
    "write_identification",
    "write_uncertainty",
]
