"""ilmshade's QGIS plugin: a Processing provider that runs the ``ilmshade`` command.

Nothing here touches ``iface`` or the settings when the plugin is created:
under ``qgis_process`` there is no ``iface`` (it is None).
"""


def classFactory(iface):  # noqa: N802 - the name QGIS calls
    """The plugin object QGIS asks for (``iface`` is None under qgis_process)."""
    from .plugin import IlmshadePlugin

    return IlmshadePlugin(iface)
