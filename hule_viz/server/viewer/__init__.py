"""The live Viser page: the exoskeleton against the wall, controls, traces and the Z-width map.

:class:`LiveViewer` (:mod:`.page`) builds the panels and runs the viewer thread; each panel is
its own module (see :mod:`.page`).
"""

from hule_viz.server.viewer.page import LiveViewer, Panel
from hule_viz.server.viewer.presets import load_presets
from hule_viz.server.viewer.status import status_html
from hule_viz.server.viewer.zwidth_panel import ZwidthPanel, load_zwidth_curve
from hule_viz.server.viewer.zwidth_plot import ELEMENT_AXIS

__all__ = [
    "ELEMENT_AXIS",
    "LiveViewer",
    "Panel",
    "ZwidthPanel",
    "load_presets",
    "load_zwidth_curve",
    "status_html",
]
