"""The grid-cell encoder pipeline: datasets now; supervised training and online training next."""
