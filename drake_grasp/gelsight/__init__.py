"""GelSight fingertip simulation: pad geometry, surface textures, renderer and Drake adapter."""
