"""Analysis and figures: floorplans and trajectories, gridness of rate maps, position decoding."""
