"""The monitored stays of a node: names checked, models loaded, orientations applied.

Shared by the node and the offline replay, so both monitor exactly the same stays
from the same parameters. A stay's model is its ``model_file`` when one is given,
else the model built from its ``cable_file`` (cached, see :mod:`model_cache`). Either
may be ``package://cable_gallop_ros/...`` (a shipped file, found wherever the package
is installed) or a path, relative to the working directory unless absolute. Stays of
the same model share one evaluator's lookup tables.
"""

from __future__ import annotations

import re
from pathlib import Path

from .errors import UserError
from .margin import MarginEvaluator
from .mechanics.angles import stay_bearing
from .model_file import ModelFileError, load_model
from .monitor import DEFAULT_AMPLITUDE_LIMIT, StaySpec
from .package_data import PackageFileError, resolve_path
from .parameters import NodeParameters
from .yaml_fields import ConfigError

# A ROS 2 topic name token: starts with a letter or underscore, then letters, digits,
# underscores (a stay's name becomes the first token of its output topics).
_TOKEN = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


class StayError(UserError, ValueError):
    """A stay cannot be monitored: bad name, missing or invalid model file."""


def check_stay_names(names: list[str]) -> list[str]:
    """The stay names, checked: at least one, each a valid topic token, no duplicates.

    Raises:
        StayError: naming the problem.
    """
    names = [n for n in names if n != ""]
    if not names:
        raise StayError("parameter stay_names is empty: name at least one stay")
    for name in names:
        if not _TOKEN.match(name):
            raise StayError(f"stay name {name!r} is not a valid ROS name token (letters, "
                            "digits and underscores, not starting with a digit)")
    duplicated = sorted({n for n in names if names.count(n) > 1})
    if duplicated:
        raise StayError(f"stay names must be unique; repeated: {', '.join(duplicated)}")
    return names


def _evaluator(name: str, values: dict, evaluators: dict[str, MarginEvaluator],
               log) -> MarginEvaluator:
    """The evaluator of one stay's model_file, else of its cable_file (shared per file)."""
    kind = "model_file" if values.get("model_file") else "cable_file"
    if not values.get(kind):
        raise StayError(f"stay {name}: set stays.{name}.model_file (from `cable-gallop "
                        f"precompute`) or stays.{name}.cable_file (a cable description)")
    given = f"{kind}:{values[kind]}"
    if given in evaluators:  # the same text names the same file (a fleet repeats it)
        return evaluators[given]
    try:
        resolved = str(Path(resolve_path(values[kind])).resolve())
        key = f"{kind}:{resolved}"
        if key not in evaluators:
            if kind == "model_file":
                model = load_model(resolved)
            else:
                # Imported here: the model builder is needed only for cable files.
                from .model_cache import model_for_cable

                built = model_for_cable(resolved)
                log(f"stay {name}: {built.note}")
                model = built.model
            evaluators[key] = MarginEvaluator(model)
    except (ModelFileError, ConfigError, PackageFileError) as exc:
        raise StayError(f"stay {name}: {exc}") from None
    evaluators[given] = evaluators[key]
    return evaluators[key]


def load_stays(params: NodeParameters, log=None) -> list[StaySpec]:
    """Every stay of ``params`` with its evaluator (model and orientation).

    Args:
        params: the node's parameters.
        log: optional callable(str) told how each cable file's model was obtained.

    Raises:
        StayError: bad names, a stay without its parameters, a missing or invalid
            model or cable file.
    """
    names = check_stay_names(params.values["stay_names"])
    evaluators: dict[str, MarginEvaluator] = {}
    stays = []
    for name in names:
        values = params.stays.get(name)
        if values is None:
            raise StayError(f"stay {name} has no parameters stays.{name}.*")
        evaluator = _evaluator(name, values, evaluators, log or (lambda line: None))
        if values["chord_bearing_deg"] >= 0.0:
            evaluator = evaluator.oriented(stay_bearing(values["chord_bearing_deg"],
                                                        values["lower_end"]))
        # the vibration path's acceptance limit is the predicted amplitude's too
        limit = values.get("accelerometer.amplitude_limit_ratio", DEFAULT_AMPLITUDE_LIMIT)
        stays.append(StaySpec(name, evaluator, float(limit)))
    return stays
