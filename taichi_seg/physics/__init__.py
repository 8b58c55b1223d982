"""Physics of the model as Taichi functions (``@ti.func``), one module per interaction.

- :mod:`.contact`: linear spring-dashpot normal force and capped viscous tangential force between
  two spheres, or a sphere and a wall (MODEL.md sections 4 and 5).
- :mod:`.substrate`: the velocity-level roll/slide projection and rolling friction (section 3).
- :mod:`.walls`: the box's walls (distance, sphere-wall force; section 5).
- :mod:`.hill`: the bent-plate profile of C2 and its slope force (section 6).
- :mod:`.neighbours`: the cell list and Verlet lists (:class:`~.neighbours.Neighbours`, data-oriented:
  fields, build, list check), section 7.
- :mod:`.guards`: the stability guards' error flags and their message table (section 7).
- :mod:`.overlaps`: pair overlaps on the host (numpy), periodic-aware, for the energy books and
  the start protocol's check.

The pair laws, substrate, walls and hill take every input as an argument and return a vector, so
they hold no state; the neighbour structure and the guards own their fields. The step order that
calls them is written once, in :mod:`taichi_seg.simulation`.
"""
