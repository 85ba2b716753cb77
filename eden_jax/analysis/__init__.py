"""Analysis and figures: floorplans and trajectories (more with the encoder issue)."""
