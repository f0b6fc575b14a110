"""What a replay runs with: the node's set-up, and how to replay a bag.

:func:`replay_setup` builds the stays, settings and status naming from a node params
file exactly as the node builds them (:class:`ReplaySetup`); :class:`ReplayOptions`
says which topics are the wind, which outputs to write and which engine to run.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .. import parameters
from ..model_file import load_model
from ..monitor import MonitorSettings, StaySpec, stay_bearings, stay_profiles
from ..package_data import package_file
from ..parameters import NODE_NAME, NodeParameters, ParameterError, load_parameters_file
from ..stays import load_stays


@dataclass(frozen=True)
class DiagnosticsNaming:
    """How the replayed /diagnostics are named and timed, and how often the stay values
    go out (the node's parameters).

    Attributes:
        use_fqn: statuses named by the node's fully qualified name (diagnostics_use_fqn).
        hardware_id: hardware_id of the anemometer status.
        period: timer period [s] (diagnostics_period).
        output_rate: rate of the per-stay topics and the fleet message [Hz] (output_rate).
    """

    use_fqn: bool = False
    hardware_id: str = "anemometer"
    period: float = 1.0
    output_rate: float = parameters.BY_NAME["output_rate"].default

    def node_label(self, namespace: str) -> str:
        """The status name before the colon for a node in ``namespace``."""
        return f"{namespace.rstrip('/')}/{NODE_NAME}" if self.use_fqn else NODE_NAME


@dataclass(frozen=True)
class ReplaySetup:
    """What a replay runs with: the node's stays, settings and status naming.

    Attributes:
        stays, settings: as for the node.
        naming: status names, timer period and output rate (default: the node's
            defaults).
        parameters: the node's parameters, whose stays' accelerometers
            (``stays.<stay>.accelerometer.*``) are replayed as the node runs them, their
            windows analysed at the sample that cuts them; None: no accelerometers.
    """

    stays: list[StaySpec]
    settings: MonitorSettings
    naming: DiagnosticsNaming = DiagnosticsNaming()
    parameters: NodeParameters | None = None


@dataclass(frozen=True)
class ReplayOptions:
    """How a bag is replayed (an archive replays each of its bags with the same).

    Attributes:
        speed_topic, direction_topic: full topic names; default: the topics ending in
            wind/speed and wind/direction.
        csv_path, mcap_path: optional outputs: the CSV (a row per stay and accepted pair,
            :data:`outputs.CSV_COLUMNS`) and the MCAP recording of the node's topics,
            alerts and /diagnostics (one bag only).
        engine: "stream" (the monitor sample by sample, as the node runs it),
            "vector" (:mod:`.vector`: the same results from whole chunks as arrays,
            many times faster; no MCAP output, not for the node's own recordings) or
            "auto" (vector when it can, else stream).
    """

    speed_topic: str | None = None
    direction_topic: str | None = None
    csv_path: str | None = None
    mcap_path: str | None = None
    engine: str = "auto"


def replay_setup(params_path: str | Path | None = None, sets: list[str] = (),
                 model_path: str | None = None, stay: str | None = None) -> ReplaySetup:
    """Stays, settings and naming from a node params file, as the node builds them.

    Args:
        params_path: ros__parameters YAML (default: the shipped config/monitor.yaml).
        sets: ``NAME=VALUE`` overrides of node parameters.
        model_path: one model file to monitor instead of the params' stays; a stay of
            that name in the params keeps its other parameters (its sensors, bearing),
            with this model instead of its own model or cable file.
        stay: that stay's name (default: the model's cable name).

    Raises:
        UserError: an invalid params file, override, stay or model file.
    """
    params = load_parameters_file(params_path or package_file("config/monitor.yaml"))
    changes = {}
    for item in sets:
        name, sep, text = item.partition("=")
        if not sep:
            raise ParameterError(f"--set expects NAME=VALUE, got {item!r}")
        if parameters.parameter(name).section == "stay":
            raise ParameterError(f"--set cannot change the stay parameter {name}")
        changes[name] = parameters.parse_text(name, text)
    params = params.with_values(changes)
    if model_path is not None:
        name = stay or load_model(model_path).cable_name
        own = params.stays.get(name, parameters.stay_defaults())
        params = NodeParameters(params.values | {"stay_names": [name]},
                                {name: own | {"model_file": str(model_path), "cable_file": ""}},
                                params.source)
    values = params.values
    stays = load_stays(params)
    settings = MonitorSettings.from_parameters(values, stay_profiles(stays),
                                               stay_bearings(stays))
    return ReplaySetup(stays, settings,
                       DiagnosticsNaming(values["diagnostics_use_fqn"], values["hardware_id"],
                                         values["diagnostics_period"], values["output_rate"]),
                       params)

