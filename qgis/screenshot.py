"""Render the ilmshade:shade dialog offscreen to a PNG (docs/images/qgis_shade_dialog.png).

Run with QGIS's Python, headless, the plugin on PYTHONPATH:

    QT_QPA_PLATFORM=offscreen PYTHONPATH=qgis /usr/bin/python3 qgis/screenshot.py DEM.tif OUT.png
"""

import sys

sys.path.insert(0, "/usr/share/qgis/python/plugins")

from qgis.core import QgsApplication, QgsProject, QgsRasterLayer  # noqa: E402

app = QgsApplication([], True)
app.initQgis()

import ilmshade_qgis  # noqa: E402
from processing.core.Processing import Processing  # noqa: E402
from processing.gui.AlgorithmDialog import AlgorithmDialog  # noqa: E402

Processing.initialize()
plugin = ilmshade_qgis.classFactory(None)
plugin.initProcessing()
QgsProject.instance().addMapLayer(QgsRasterLayer(sys.argv[1], "lidar_1m_nodata"))
dialog = AlgorithmDialog(QgsApplication.processingRegistry().createAlgorithmById("ilmshade:shade"))
dialog.resize(1000, 760)
dialog.show()
for _ in range(20):
    app.processEvents()
if not dialog.grab().save(sys.argv[2]):
    sys.exit(f"Error: cannot write {sys.argv[2]}")
app.exitQgis()
