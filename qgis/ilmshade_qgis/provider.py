"""The ``ilmshade`` Processing provider: five algorithms and the setting naming the command."""

import os

from qgis.core import QgsProcessingProvider
from qgis.PyQt.QtGui import QIcon

from .algorithm import IlmshadeAlgorithm
from .runner import SETTING
from .specs import COMMANDS

_ICON = os.path.join(os.path.dirname(__file__), "icon.png")


class IlmshadeProvider(QgsProcessingProvider):
    """Provider id ``ilmshade``: ``ilmshade:shade``, ``ilm``, ``hillshade``, ``svf``, ``openness``."""

    def id(self):
        return "ilmshade"

    def name(self):
        return "ilmshade"

    def longName(self):  # noqa: N802 - QGIS's name
        return "ilmshade (Lambert × Intensity Level Map)"

    def icon(self):
        return QIcon(_ICON) if os.path.exists(_ICON) else QgsProcessingProvider.icon(self)

    def load(self):
        from processing.core.ProcessingConfig import ProcessingConfig, Setting

        ProcessingConfig.settingIcons[self.name()] = self.icon()
        ProcessingConfig.addSetting(Setting(
            self.name(), SETTING, "ilmshade executable", "", valuetype=Setting.FILE))
        ProcessingConfig.readSettings()
        self.refreshAlgorithms()
        return True

    def unload(self):
        from processing.core.ProcessingConfig import ProcessingConfig

        ProcessingConfig.removeSetting(SETTING)

    def loadAlgorithms(self):  # noqa: N802 - QGIS's name
        for name in COMMANDS:
            self.addAlgorithm(IlmshadeAlgorithm(name))

    def supportedOutputRasterLayerExtensions(self):  # noqa: N802 - QGIS's name
        return ["tif", "tiff", "png"]

    def defaultRasterFileExtension(self):  # noqa: N802 - QGIS's name
        return "tif"
