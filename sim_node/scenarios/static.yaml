# Static benchmark (paper §5.4): 8 hotspots, no arrivals, no failures, wind 5 m/s, slope 0, spread on.
# Everything is the base file's.
name: static
