"""The model registry: every model of the descent under its name, with what the rest reads of it.

:class:`ModelKind` is one model: its name (the ``model`` parameter's value), its :class:`Model`
class (built from the parameters and an optional coefficient table; the class gives the state and
output columns, the initial state, the kick, the world poses and vectors, the compiled kernels),
the ``ground_contact`` event's columns, the visualisation's axes, its kick, whether the batch's
vectorised kernels fly it, what the analysis reads (:class:`AnalysisColumns`) and whether
``identify`` can fit it. Each model's module calls :func:`register` at import; :data:`MODULES` (the
registry line) names them. :func:`kind` looks a model up by name, :func:`kind_of_columns` by its
output columns, :func:`names` lists them; :func:`model_of` builds the model of a parameter set;
:func:`kick_refusal` says why a kick cannot apply to a model (a :class:`KickRefusal`).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import NamedTuple

#: The modules of the models, imported (and so registered) on the first look-up.
MODULES = ("parachute_sim.physics.model", "parachute_sim.physics.spatial", "parachute_sim.physics.point_mass")

#: The world axes of a model's motion: x, y and z, or x and z (a motion in the world x-z plane).
SPACE_AXES, PLANE_AXES = (0, 1, 2), (0, 2)

_KINDS: dict[str, ModelKind] = {}


@dataclass(frozen=True)
class AnalysisColumns:
    """What the analysis reads of a model's output columns (names of its ``output_names``)."""

    #: The load's horizontal position (m): the drift and the touchdown point.
    position: tuple[str, ...]
    #: The load's velocity components (m/s) given at touchdown.
    velocity: tuple[str, ...]
    #: The swing angle (rad) whose oscillations are analysed; None: the model has no swing.
    swing: str | None
    #: Whether the columns are those of a motion in space (east, north, up; a ground track).
    in_space: bool


@dataclass(frozen=True)
class ModelKind:
    """One model of the descent, as the simulator, the node, the recorder and the analysis use it."""

    #: The ``model`` parameter's value.
    name: str
    #: One line on what the model is.
    description: str
    #: The model class: ``model(params, table=None)`` is the model of a parameter set (its
    #: ``state_names``, ``output_names``, ``air_components``, ``initial_state``, ``kicked``,
    #: ``world_motion``, ``world_vectors``, ``compiled``).
    model: type
    #: The output columns the ``ground_contact`` event carries.
    contact_values: tuple[str, ...]
    #: The world axes of the motion (:data:`SPACE_AXES` or :data:`PLANE_AXES`).
    world_axes: tuple[int, ...]
    #: Whether the model has a swing angle a gamma kick turns (False: a kick is refused).
    kicks: bool
    #: Whether its kick takes an azimuth (False: it kicks in its plane, azimuth 0 only).
    kick_azimuth: bool
    #: Whether the batch's vectorised kernels fly it (False: each case is flown by the Simulator).
    batch_kernels: bool
    #: What the analysis reads of its output columns.
    analysis: AnalysisColumns
    #: Whether ``identify`` can fit its parameters to a flight.
    identifiable: bool
    #: The parameters its flight does not depend on (a recording may lack them without a warning).
    ignored_parameters: frozenset = frozenset()
    #: Whether it flies ``start: release`` (the drop: free fall, deployment, inflation); False: it
    #: starts at steady descent only.
    releases: bool = False

    @property
    def state_names(self) -> tuple[str, ...]:
        """The integrated state's names."""
        return self.model.state_names

    @property
    def output_names(self) -> tuple[str, ...]:
        """The output row's names: the CSV columns and the ``~/state`` row."""
        return self.model.output_names

    @property
    def state_label(self) -> str:
        """The ``~/state`` layout's label: the output names, comma-separated."""
        return ",".join(self.output_names)

    def build(self, params, table=None):
        """The model of ``params`` (``table``: its coefficient table when already loaded)."""
        return self.model(params, table)


class KickRefusal(NamedTuple):
    """Why a kick is refused: ``reason``, and whether it is the kick's azimuth that is refused
    (the reason then starts with 'needs model ...', for the caller to name the azimuth before it)."""

    reason: str
    of_azimuth: bool


def register(model_kind: ModelKind) -> ModelKind:
    """Add ``model_kind`` under its name (a model's module calls it at import)."""
    _KINDS[model_kind.name] = model_kind
    return model_kind


def _kinds() -> dict[str, ModelKind]:
    for module in MODULES:
        importlib.import_module(module)
    return _KINDS


def kinds() -> tuple[ModelKind, ...]:
    """The registered models, in the order of :data:`MODULES`."""
    return tuple(_kinds().values())


def names() -> tuple[str, ...]:
    """The registered models' names, in the order of :data:`MODULES`."""
    return tuple(_kinds())


def kind(name: str) -> ModelKind:
    """The model registered as ``name``; KeyError for another name (the parameters refuse it)."""
    return _kinds()[name]


def kind_of_columns(columns) -> ModelKind | None:
    """The model whose output columns are ``columns`` (in its order), or None."""
    columns = tuple(columns)
    return next((k for k in _kinds().values() if k.output_names == columns), None)


def model_of(params, table=None):
    """The model ``params.model`` names, for ``params`` (``table``: its coefficient table)."""
    return kind(params.model).build(params, table)


def kick_refusal(model_kind: ModelKind, azimuth: float = 0.0) -> KickRefusal | None:
    """Why a gamma kick toward ``azimuth`` (rad) cannot apply to ``model_kind``, or None: a model
    without a swing angle has no kick; one that kicks in its plane takes azimuth 0 only."""
    if not model_kind.kicks:
        return KickRefusal(f"model '{model_kind.name}' has no swing angle: a gamma kick does not "
                           "apply to it (leave the kick out)", False)
    if azimuth != 0.0 and not model_kind.kick_azimuth:
        takers = " or ".join(repr(k.name) for k in _kinds().values() if k.kick_azimuth)
        return KickRefusal(f"needs model {takers} (model '{model_kind.name}' kicks in its plane; "
                           "use azimuth 0 or leave it out)", True)
    return None
