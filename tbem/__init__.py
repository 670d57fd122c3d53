"""tbem: unsteady free-wake BEM for flapping-wing propulsors."""
__version__ = "0.1.0"
