"""Mission planning (docs/mission-planning.md): ``mission.ini`` -> a steered trajectory and the
sensors' availability from its geometry.  Modules: ``spec`` (the file), ``path`` (lines and
arcs in a local map), ``plan`` (the legs), ``guidance`` (the closed loop on the simulator's own
integrator), ``availability`` (the mask functions), ``run`` (a working directory's plan),
``figure`` (navlab-plan's figures)."""
