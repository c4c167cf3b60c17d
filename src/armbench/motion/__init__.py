"""What the arm is asked to do: joint profiles (polynomials, trapezoidal, via points,
sinusoids, steps) and Cartesian paths turned into joint references
(:mod:`~armbench.motion.trajectory`)."""
