"""The figures of bedsim (`figures`), drawn with matplotlib, the ``bedsim[plot]`` extra."""
