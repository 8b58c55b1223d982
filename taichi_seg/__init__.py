"""taichi-seg: discrete-element simulation of segregation by friction on a shaken plate.

Quasi-3D steel spheres (2D translation, 3D rotation) rolling and sliding on a horizontally shaken
plate, after Kondic et al., "Segregation by friction" (EPL 2003). The physics contract is MODEL.md.

Public API::

    import taichi_seg
    params = taichi_seg.load_params("c2", overrides={"drive.amplitude": 0.018})
    sim = taichi_seg.Simulation(params, species, arch="cpu")   # species: (R, N) int array
    sim.set_state(position=..., velocity=..., angular_velocity=...)
    sim.run(10.0)                                              # seconds of simulated time
    snap = sim.snapshot()                                      # numpy copies

Importing this package does not import or initialise Taichi; creating a Simulation does.
"""

from .errors import ConfigError, SimulationError, TaichiSegError
from .params import ABSENT, ROUGH, SMOOTH, Params, load_params
from .snapshot import DISSIPATION_CHANNELS, Snapshot

__version__ = "0.1.0"


def __getattr__(name):
    # Simulation pulls in Taichi; load it only when asked for.
    if name == "Simulation":
        from .simulation import Simulation

        return Simulation
    raise AttributeError(f"module 'taichi_seg' has no attribute {name!r}")


__all__ = [
    "ABSENT", "ROUGH", "SMOOTH", "ConfigError", "DISSIPATION_CHANNELS", "Params", "Simulation",
    "SimulationError", "Snapshot", "TaichiSegError", "load_params", "__version__",
]
