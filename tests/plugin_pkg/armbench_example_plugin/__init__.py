"""armbench plugins from outside armbench: a sliding-mode controller (``sliding_mode``), a
sinusoidal torque disturbance (``disturbance``), a pendulum arm (``pendulum``) and a study
comparing the controller with PD on it (``study``). Importing a module registers what it
defines; importing the package registers nothing."""
