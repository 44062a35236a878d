# Scale suite, medium = the benchmark layout (paper §5.6), no events, spread off.
name: scale-medium
fire:
  spread: false                 # paper §2.4: spread disabled in the scale scenarios
