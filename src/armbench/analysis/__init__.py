"""Numbers about runs and loops: tracking and disturbance metrics
(:mod:`~armbench.analysis.metrics`), linear analysis of joint loops
(:mod:`~armbench.analysis.linear`) and the batch statistics
(:mod:`~armbench.analysis.stats`)."""
