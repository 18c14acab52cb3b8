"""Version of the smc_pin package."""

__version__ = "0.1.0"
