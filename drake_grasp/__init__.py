"""drake_grasp: a Drake rebuild of 'The Feeling of Success' (Calandra et al., CoRL 2017)."""

__version__ = "0.1.0"
