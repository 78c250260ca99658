"""One Processing algorithm per raster command: its parameters from :mod:`.specs`, run by :mod:`.runner`."""

import os

from qgis.core import (
    QgsProcessingAlgorithm,
    QgsProcessingException,
    QgsProcessingParameterBand,
    QgsProcessingParameterBoolean,
    QgsProcessingParameterDefinition,
    QgsProcessingParameterEnum,
    QgsProcessingParameterFile,
    QgsProcessingParameterNumber,
    QgsProcessingParameterRasterDestination,
    QgsProcessingParameterRasterLayer,
    QgsProcessingParameterString,
)
from qgis.PyQt.QtCore import QVariant

from . import runner
from .specs import COMMANDS, full_arguments, given_values, help_html


def _is_null(value):
    return value is None or (isinstance(value, QVariant) and value.isNull())


class IlmshadeAlgorithm(QgsProcessingAlgorithm):
    """``ilmshade:COMMAND``: runs ``ilmshade COMMAND IN OUT [options]`` with the options given."""

    def __init__(self, command):
        super().__init__()
        self.command = command
        self.spec = COMMANDS[command]

    def createInstance(self):  # noqa: N802 - QGIS's name
        return IlmshadeAlgorithm(self.command)

    def name(self):
        return self.command

    def displayName(self):  # noqa: N802 - QGIS's name
        return self.spec.display

    def shortHelpString(self):  # noqa: N802 - QGIS's name
        return help_html(self.command)

    def shortDescription(self):  # noqa: N802 - QGIS's name
        return self.spec.help.split(". ")[0] + "."

    def helpUrl(self):  # noqa: N802 - QGIS's name
        return ""

    def tags(self):
        return ["hillshade", "relief", "terrain", "dem", "lidar", "ilm", "svf", "openness", "ilmshade"]

    def initAlgorithm(self, config=None):  # noqa: N802 - QGIS's name
        self.addParameter(QgsProcessingParameterRasterLayer("INPUT", "Elevation (DEM)"))
        for spec in self.spec.specs:
            parameter = self._parameter(spec)
            parameter.setFlags(parameter.flags() | QgsProcessingParameterDefinition.FlagOptional)
            if spec.advanced:
                parameter.setFlags(parameter.flags() | QgsProcessingParameterDefinition.FlagAdvanced)
            parameter.setHelp(spec.help)
            self.addParameter(parameter)
        self.addParameter(QgsProcessingParameterRasterDestination("OUTPUT", self.spec.output_label))

    @staticmethod
    def _parameter(spec):
        label = spec.title
        if spec.kind in ("float", "int"):
            kind = QgsProcessingParameterNumber.Double if spec.kind == "float" else QgsProcessingParameterNumber.Integer
            return QgsProcessingParameterNumber(spec.name, label, type=kind, defaultValue=None, optional=True)
        if spec.kind == "band":
            return QgsProcessingParameterBand(spec.name, label, defaultValue=None, parentLayerParameterName="INPUT",
                                              optional=True)
        if spec.kind in ("enum", "mode"):
            return QgsProcessingParameterEnum(spec.name, label, options=list(spec.choices), defaultValue=None,
                                              optional=True, usesStaticStrings=True)
        if spec.kind == "flag":
            return QgsProcessingParameterBoolean(spec.name, label, defaultValue=False, optional=True)
        if spec.kind == "file":
            return QgsProcessingParameterFile(spec.name, label, behavior=QgsProcessingParameterFile.File,
                                              optional=True)
        return QgsProcessingParameterString(spec.name, label, defaultValue=None, optional=True)

    def _given(self, parameters, context):
        """The parameters given, as plain Python values (those left out are not there)."""
        values = {}
        for spec in self.spec.specs:
            value = parameters.get(spec.name)
            if _is_null(value) or (isinstance(value, str) and not value.strip()):
                continue
            if spec.kind in ("float",):
                value = self.parameterAsDouble(parameters, spec.name, context)
            elif spec.kind in ("int", "band"):
                value = self.parameterAsInt(parameters, spec.name, context)
                if spec.kind == "band" and value <= 0:
                    continue
            elif spec.kind in ("enum", "mode"):
                value = self.parameterAsEnumString(parameters, spec.name, context)
            elif spec.kind == "flag":
                value = self.parameterAsBoolean(parameters, spec.name, context)
                if not value:
                    continue
            else:
                value = self.parameterAsString(parameters, spec.name, context)
            values[spec.name] = value
        return given_values(values)

    def _input_path(self, parameters, context):
        layer = self.parameterAsRasterLayer(parameters, "INPUT", context)
        if layer is None:
            raise QgsProcessingException(f"{parameters.get('INPUT')!r} is not a raster layer QGIS can open")
        if layer.providerType() != "gdal":
            raise QgsProcessingException(f"{layer.name()}: ilmshade reads files GDAL opens; this layer comes "
                                         f"from the {layer.providerType()} provider")
        return layer.source()

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802 - QGIS's name
        given = self._given(parameters, context)
        output = self.parameterAsOutputLayer(parameters, "OUTPUT", context)
        source = self._input_path(parameters, context)
        try:
            executable = runner.find_executable(_setting(), os.environ)
            arguments = full_arguments(executable, self.command, source, output, given, runner.progress_arguments())
        except runner.CommandError as err:
            raise QgsProcessingException(str(err)) from None
        feedback.pushCommandInfo(runner.joined(arguments))

        def progress(report):
            feedback.setProgressText(report.phase)
            feedback.setProgress(report.percent)

        def message(line):
            if line.startswith("Warning:"):
                feedback.pushWarning(line)
            elif not line.startswith("Error:"):
                feedback.pushInfo(line)

        try:
            outcome = runner.run_command(arguments, environ=runner.command_environment(os.environ),
                                         on_progress=progress, on_message=message,
                                         is_cancelled=feedback.isCanceled)
        except runner.CommandError as err:
            raise QgsProcessingException(str(err)) from None
        for line in outcome.stdout.splitlines():
            feedback.pushInfo(line)
        if outcome.cancelled:  # an error, so that Processing loads no output and a model stops
            raise QgsProcessingException("Cancelled: the command was stopped and wrote nothing")
        if outcome.returncode != 0:
            raise QgsProcessingException(runner.failure_message(executable, outcome))
        return {"OUTPUT": output}

    def flags(self):
        return super().flags() | QgsProcessingAlgorithm.FlagCanCancel

    def group(self):
        return ""

    def groupId(self):  # noqa: N802 - QGIS's name
        return ""


def _setting():
    """The Processing setting's value (empty where unset)."""
    from processing.core.ProcessingConfig import ProcessingConfig

    return ProcessingConfig.getSetting(runner.SETTING) or ""
