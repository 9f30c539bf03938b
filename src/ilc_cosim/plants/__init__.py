"""Plants the master steps: the :class:`Plant` protocol, :class:`CasadiPlant` (the model
itself) and :class:`FmuPlant` (any FMI 2.0 / 3.0 co-simulation FMU, through fmpy), with the
archive checks every FMU passes before it is loaded."""

from ilc_cosim.plants.casadi_plant import CasadiPlant
from ilc_cosim.plants.fmu_plant import FmuPlant
from ilc_cosim.plants.protocol import Plant, resolve_names

__all__ = ["Plant", "CasadiPlant", "FmuPlant", "resolve_names"]
