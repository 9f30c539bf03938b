"""FMI co-simulation: export plant models as FMUs and step any FMU as a plant."""

from ilc_cosim.fmu.export import default_fmu_dir, ensure_fmu, export_fmu, fmu_file_name
from ilc_cosim.fmu.plant import FmuPlant

__all__ = ["export_fmu", "ensure_fmu", "default_fmu_dir", "fmu_file_name", "FmuPlant"]
