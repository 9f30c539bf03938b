"""CasADi plant model -> FMI 2.0 / 3.0 co-simulation FMU: C code, XML, wrapper, build, zip."""

from ilc_cosim.export.exporter import default_fmu_dir, ensure_fmu, export_fmu, fmu_file_name

__all__ = ["export_fmu", "ensure_fmu", "default_fmu_dir", "fmu_file_name"]
