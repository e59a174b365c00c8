"""The parts of a plan's tables shared by the plan and its stage types: factors,
responses, failure policies and the base of every stage's table (:class:`StageSpec`).

Each stage type's own table (its schema) lives with the stage type in
:mod:`plugdem.calibration.stages`; the plan (:mod:`plugdem.calibration.plan`) puts them
together. Errors name the key, the value and what is allowed.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, ClassVar, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

if TYPE_CHECKING:  # annotations only: the plan imports this module
    from plugdem.calibration.plan import CalibrationBlock

_FACTOR_FORBIDDEN = set("*^,=:() \t\n")


class PlanModel(BaseModel):
    """A table of a plan: unknown keys are refused, aliases (``from``) accepted."""

    model_config = ConfigDict(extra="forbid", populate_by_name=True)


# ---- physical bounds ------------------------------------------------------------------
# A parameter's physical bounds are its record field's (plugdem.materials: Material,
# Interaction, BondSpec Field metadata), resolved by plugdem.presets.parameter_bounds;
# a factor's own `bounds` key narrows them. Defaults by a response's units:
_UNIT_BOUNDS = {"deg": (0.0, 90.0), "%": (0.0, 100.0), "n": (0.0, math.inf),
                "pa": (0.0, math.inf), "kpa": (0.0, math.inf), "mpa": (0.0, math.inf)}


def default_param_bounds(path: str) -> tuple[float, float]:
    """Physical limits of a parameter from its path: a record field's ``Field`` bounds
    (``interactions.*.restitution`` → [0, 1], ``materials.*.poisson`` → [0, 0.5)), see
    :func:`plugdem.presets.parameter_bounds`. Open ends (``gt``/``lt``) are kept by
    :attr:`FactorSpec.physical_range`; this tuple gives the end values."""
    from plugdem.presets import parameter_bounds

    return parameter_bounds(path).as_tuple()


def fmt_bounds(b: tuple[float, float]) -> str:
    return f"[{b[0]:g}, {b[1]:g}]"


# ---- blocks' parts --------------------------------------------------------------------
class FactorSpec(PlanModel):
    """One calibrated parameter: a dotted path into the preset and its search range."""

    name: str = Field(description="dotted parameter path, e.g. "
                      "interactions.substrate-substrate.restitution")
    low: float
    high: float
    units: str = ""
    log: bool = False
    bounds: tuple[float, float] | None = None
    also: dict[str, float] = Field(default_factory=dict, description=(
        "other parameter paths set from this factor: path = multiplier (a list means "
        "multiplier 1), e.g. a bond's shear stress tied to its normal stress"))

    @field_validator("also", mode="before")
    @classmethod
    def _also(cls, v: Any) -> Any:
        if isinstance(v, list | tuple):
            return dict.fromkeys(v, 1.0)
        return v

    @field_validator("name")
    @classmethod
    def _name(cls, v: str) -> str:
        bad = sorted(set(v) & _FACTOR_FORBIDDEN)
        if not v or bad:
            raise ValueError(f"a factor name is a dotted parameter path without "
                             f"* ^ , = : brackets or spaces; got {v!r}")
        return v

    @model_validator(mode="after")
    def _range(self) -> FactorSpec:
        if not (math.isfinite(self.low) and math.isfinite(self.high)):
            raise ValueError(f"factor {self.name}: low and high must be finite numbers, "
                             f"got low={self.low}, high={self.high}")
        if not self.low < self.high:
            raise ValueError(f"factor {self.name}: low ({self.low:g}) must be below high "
                             f"({self.high:g})")
        if self.log and self.low <= 0:
            raise ValueError(f"factor {self.name}: log = true needs low > 0, got "
                             f"{self.low:g}")
        if self.bounds is not None and not self.bounds[0] < self.bounds[1]:
            raise ValueError(f"factor {self.name}: bounds {list(self.bounds)} must be "
                             "[lower, upper] with lower < upper")
        from plugdem.presets import parameter_bounds

        phys = parameter_bounds(self.name)
        if self.bounds is not None and not phys.contains_range(*self.bounds):
            raise ValueError(f"factor {self.name}: bounds {fmt_bounds(self.bounds)} leave "
                             f"the physical range {phys} of this parameter")
        if not self.physical_range.contains_range(self.low, self.high):
            raise ValueError(f"factor {self.name}: range [{self.low:g}, {self.high:g}] "
                             f"leaves its physical bounds {self.physical_range}"
                             + ("" if self.bounds else " (the parameter's own; "
                                "'bounds' can narrow them)"))
        return self

    @property
    def physical_range(self):
        """The values the factor may take (:class:`plugdem.materials.Bounds`): its
        ``bounds`` if given (closed), else the parameter's physical bounds."""
        from plugdem.materials import Bounds
        from plugdem.presets import parameter_bounds

        if self.bounds:
            return Bounds(float(self.bounds[0]), float(self.bounds[1]))
        return parameter_bounds(self.name)

    @property
    def physical_bounds(self) -> tuple[float, float]:
        return self.physical_range.as_tuple()

    @property
    def alias(self):
        """The factor as a :class:`plugdem.presets.Alias` that sets its own path and its
        ``also`` paths (× their multipliers): the one alias mechanism of the presets."""
        from plugdem.presets import Alias

        return Alias(self.name, ((self.name, 1.0),
                                 *((p, float(m)) for p, m in self.also.items())),
                     source="the plan's factor", description="with its 'also' paths")

    def to_factor(self, low: float | None = None, high: float | None = None):
        from plugdem.doe import Factor

        return Factor(name=self.name, low=self.low if low is None else low,
                      high=self.high if high is None else high, units=self.units,
                      log=self.log)


class ResponseSpec(PlanModel):
    """A measured response: its target (mean of the lab tests) and spread (their SD)."""

    name: str
    target: float | None = None
    spread: float | None = Field(None, gt=0)
    units: str = ""
    bounds: tuple[float, float] | None = None
    importance: float = Field(1.0, gt=0)

    @model_validator(mode="after")
    def _check(self) -> ResponseSpec:
        if self.target is not None and not math.isfinite(self.target):
            raise ValueError(f"response {self.name}: target must be finite, got "
                             f"{self.target}")
        if self.bounds is not None and not self.bounds[0] < self.bounds[1]:
            raise ValueError(f"response {self.name}: bounds {list(self.bounds)} must be "
                             "[lower, upper] with lower < upper")
        return self

    def physical_bounds(self, units: str = "") -> tuple[float, float]:
        if self.bounds:
            return tuple(self.bounds)
        return _UNIT_BOUNDS.get((self.units or units).strip().lower(), (-math.inf, math.inf))


class _Policy(PlanModel):
    max_failures: int | None = Field(None, ge=0)
    max_failure_fraction: float | None = Field(None, ge=0, le=1)


class FailurePolicy(_Policy):
    """When failed runs stop the campaign (per stage). Default: any failure does."""


class StageSpec(_Policy):
    """The base of a stage's plan table; each stage type subclasses it (with its
    ``type: Literal[...]`` tag) in its own module of :mod:`plugdem.calibration.stages`."""

    #: stage types whose result may feed this one (its ``from`` key, or the latest
    #: earlier stage of one of these types)
    sources: ClassVar[tuple[str, ...]] = ()
    #: whether the stage runs experiments whose records a ``bayes`` stage can reuse
    runs_experiments: ClassVar[bool] = True
    #: whether it needs the block's responses (a block of stages that do not may leave
    #: them out) and the block's factors (likewise)
    needs_responses: ClassVar[bool] = True
    needs_factors: ClassVar[bool] = True

    name: str | None = None

    @property
    def label(self) -> str:
        return self.name or self.type  # type: ignore[attr-defined]

    def active_factors(self, block: CalibrationBlock, index: int) -> int | None:
        """How many factors this stage (``block.stages[index]``) leaves active, when the
        plan alone says it (None: only the runs will tell)."""
        return None


Alpha = Literal["rotatable", "face", "inscribed", "spherical", "orthogonal"] | float
