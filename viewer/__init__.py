"""Live GGUI viewer of taichi-seg: ``python -m viewer [c1|c2|RUN_DIR]`` or ``taichi-seg view``.

:mod:`viewer.controller` holds all the control logic (testable without a display);
:mod:`viewer.app` opens the window and maps keys and widgets onto it. The viewer imports
taichi_seg, never the reverse.
"""

from .controller import ViewerController

__all__ = ["ViewerController"]
