"""The plugin object: it adds the ilmshade Processing provider, in the desktop and under qgis_process."""

from qgis.core import QgsApplication


class IlmshadePlugin:
    """Registers :class:`~.provider.IlmshadeProvider`; the constructor only keeps ``iface``."""

    def __init__(self, iface):
        self.iface = iface  # None under qgis_process; not used
        self.provider = None

    def initProcessing(self):  # noqa: N802 - the name QGIS calls (qgis_process calls only this)
        if self.provider is None:
            from .provider import IlmshadeProvider

            self.provider = IlmshadeProvider()
            QgsApplication.processingRegistry().addProvider(self.provider)

    def initGui(self):  # noqa: N802 - the name QGIS calls
        self.initProcessing()

    def unload(self):
        if self.provider is not None:
            QgsApplication.processingRegistry().removeProvider(self.provider)
            self.provider = None
