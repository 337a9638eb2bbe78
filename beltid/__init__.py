"""beltid: identification of flexible-belt material parameters with an ANCF belt-drive model inside."""

__version__ = "0.1.0"
