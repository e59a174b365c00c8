"""Campaign plans: the TOML file that says what to calibrate and how.

A plan names a preset, optional fixed parameters, and one or more ``[[calibration]]``
blocks run in order. Each block names a registered experiment and its settings, the
measured response(s) with their target and spread, the factors (dotted parameter paths
into the preset with search ranges) and the stages to run: ``screening``, ``ascent``,
``rsm``, ``optimise``, ``verify``, ``joint``, ``check``, ``bayes``. Every key is
documented in ``docs/campaigns.md``.

:func:`load_plan` reads and validates a plan: first the shape of every table (pydantic,
unknown keys rejected), then the plan as a whole (names that refer to other blocks or
stages, targets inside physical bounds, designs that fit their factor count…). Every
problem is reported at once in a :class:`PlanError`, each naming the key, the value
and what is allowed.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

STAGE_TYPES = ("screening", "ascent", "rsm", "optimise", "verify", "joint", "check",
               "bayes")
# stage types whose runs a bayes stage can use
RUN_STAGE_TYPES = ("screening", "ascent", "rsm", "verify", "joint", "check", "bayes")
_FACTOR_FORBIDDEN = set("*^,=:() \t\n")


class PlanError(ValueError):
    """A plan that cannot be run. ``problems`` lists each one (key: what is wrong)."""

    def __init__(self, problems: list[str], source: str = "plan"):
        self.problems = list(problems)
        self.source = source
        head = (f"{source}: {len(problems)} problem{'s' if len(problems) != 1 else ''}"
                if len(problems) != 1 else f"{source}:")
        body = "\n".join(f"- {p}" for p in problems) if len(problems) != 1 else \
            f" {problems[0]}"
        super().__init__(head + ("\n" if len(problems) != 1 else "") + body)


class _Model(BaseModel):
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


def _fmt_bounds(b: tuple[float, float]) -> str:
    return f"[{b[0]:g}, {b[1]:g}]"


# ---- blocks' parts --------------------------------------------------------------------
class FactorSpec(_Model):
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
            raise ValueError(f"factor {self.name}: bounds {_fmt_bounds(self.bounds)} leave "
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

    def to_factor(self, low: float | None = None, high: float | None = None):
        from plugdem.doe import Factor

        return Factor(name=self.name, low=self.low if low is None else low,
                      high=self.high if high is None else high, units=self.units,
                      log=self.log)


class ResponseSpec(_Model):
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


class _Policy(_Model):
    max_failures: int | None = Field(None, ge=0)
    max_failure_fraction: float | None = Field(None, ge=0, le=1)


class FailurePolicy(_Policy):
    """When failed runs stop the campaign (per stage). Default: any failure does."""


class _Stage(_Policy):
    name: str | None = None

    @property
    def label(self) -> str:
        return self.name or self.type  # type: ignore[attr-defined]


class ScreeningStage(_Stage):
    type: Literal["screening"]
    design: Literal["plackett_burman", "fractional_factorial", "full_factorial"] = \
        "plackett_burman"
    runs: int | None = Field(None, ge=4)
    fraction: int | None = Field(None, ge=1)
    generators: list[str] | None = None
    resolution: int | None = Field(None, ge=3)
    centre_points: int = Field(0, ge=0)
    p_value: float | None = Field(None, gt=0, lt=1)
    top_k: int | None = Field(None, ge=1)
    response: str | None = None

    @model_validator(mode="after")
    def _check(self) -> ScreeningStage:
        if self.p_value is not None and self.top_k is not None:
            raise ValueError("give either p_value (select factors with p < p_value) or "
                             "top_k (the k largest |effects|), not both")
        if self.runs is not None and self.design != "plackett_burman":
            raise ValueError(f"'runs' is for design = 'plackett_burman', not {self.design!r}")
        given = [k for k in ("fraction", "generators", "resolution") if getattr(self, k)]
        if self.design == "fractional_factorial" and len(given) != 1:
            raise ValueError("design = 'fractional_factorial' needs exactly one of fraction, "
                             f"generators, resolution; got {given or 'none'}")
        if self.design != "fractional_factorial" and given:
            raise ValueError(f"{', '.join(given)} only apply to design = "
                             "'fractional_factorial'")
        return self

    @property
    def selection(self) -> tuple[str, float]:
        if self.top_k is not None:
            return "top_k", self.top_k
        return "p_value", self.p_value if self.p_value is not None else 0.05


class AscentStage(_Stage):
    type: Literal["ascent"]
    from_: str | None = Field(None, alias="from")
    direction: dict[str, float] | None = None
    start: dict[str, float] | None = None
    increment: dict[str, float] | None = None
    step: float = Field(1.0, gt=0)
    key: str | None = None
    max_steps: int = Field(10, ge=1, le=200)
    batch: int = Field(3, ge=1)
    patience: int = Field(2, ge=1)
    response: str | None = None
    region_half_width: float | dict[str, float] | None = None
    choose: Literal["best", "crossing"] = "best"

    @model_validator(mode="after")
    def _check(self) -> AscentStage:
        if (self.start is None) != (self.increment is None):
            raise ValueError("an explicit path needs both 'start' and 'increment' (actual "
                             "units, one value per factor)")
        if self.start is not None and set(self.start) != set(self.increment or {}):
            raise ValueError(f"'start' and 'increment' must name the same factors; got "
                             f"{sorted(self.start)} and {sorted(self.increment or {})}")
        if self.direction is not None and self.start is not None:
            raise ValueError("give a 'direction' (coded) or an explicit path "
                             "('start' + 'increment'), not both")
        if (self.direction is not None or self.start is not None) and self.from_:
            raise ValueError("'from' takes the direction from a screening model; it cannot "
                             "be combined with 'direction' or 'start'")
        if self.direction is not None and not any(v != 0 for v in self.direction.values()):
            raise ValueError("'direction' must have at least one non-zero component")
        if isinstance(self.region_half_width, float | int) and self.region_half_width <= 0:
            raise ValueError(f"region_half_width must be positive, got "
                             f"{self.region_half_width}")
        return self

    @property
    def explicit_factors(self) -> list[str] | None:
        if self.direction is not None:
            return list(self.direction)
        if self.start is not None:
            return list(self.start)
        return None


_ALPHA = Literal["rotatable", "face", "inscribed", "spherical", "orthogonal"] | float


class RsmStage(_Stage):
    type: Literal["rsm"]
    from_: str | None = Field(None, alias="from")
    design: Literal["central_composite", "box_behnken", "full_factorial"] = \
        "central_composite"
    alpha: _ALPHA = "rotatable"
    fraction: int = Field(0, ge=0)
    centre_points: int | None = Field(None, ge=0)
    model: Literal["quadratic", "linear", "interaction", "reduced"] = "quadratic"
    factors: list[str] | None = None
    ranges: dict[str, tuple[float, float]] | None = None
    responses: list[str] | None = None

    @model_validator(mode="after")
    def _check(self) -> RsmStage:
        for name, (lo, hi) in (self.ranges or {}).items():
            if not lo < hi:
                raise ValueError(f"ranges.{name}: low ({lo:g}) must be below high ({hi:g})")
        return self


class OptimiseStage(_Stage):
    type: Literal["optimise"]
    from_: str | None = Field(None, alias="from")
    limit: float = Field(1.0, gt=0)
    starts: int = Field(20, ge=1)
    solutions: int = Field(5, ge=1)
    responses: list[str] | None = None

    @model_validator(mode="before")
    @classmethod
    def _spelling(cls, data: Any) -> Any:
        if isinstance(data, dict) and data.get("type") == "optimize":
            data = {**data, "type": "optimise"}
        return data


class VerifyStage(_Stage):
    type: Literal["verify"]
    from_: str | None = Field(None, alias="from")
    replicates: int = Field(3, ge=1)
    tolerance_percent: float | None = Field(None, gt=0)
    tolerance_spreads: float | None = Field(None, gt=0)
    responses: list[str] | None = None


class CheckStage(_Stage):
    type: Literal["check"]
    replicates: int = Field(1, ge=1)
    expect: dict[str, tuple[float, float]] | None = None

    @model_validator(mode="after")
    def _check(self) -> CheckStage:
        for name, (lo, hi) in (self.expect or {}).items():
            if not lo <= hi:
                raise ValueError(f"expect.{name}: [{lo:g}, {hi:g}] needs lower <= upper")
        return self


class JointStage(_Stage):
    type: Literal["joint"]
    with_: list[str] = Field(alias="with", min_length=1)
    factors: list[str] = Field(min_length=1)
    ranges: dict[str, tuple[float, float]] | None = None
    half_width: float = Field(0.5, gt=0)
    design: Literal["central_composite", "box_behnken", "full_factorial"] = \
        "central_composite"
    alpha: _ALPHA = "face"
    centre_points: int | None = Field(None, ge=0)
    model: Literal["quadratic", "linear", "interaction", "reduced"] = "quadratic"
    limit: float = Field(1.0, gt=0)
    limits_spreads: float = Field(3.0, gt=0)
    replicates: int = Field(2, ge=0)
    adopt: bool = False
    tradeoff_weights: list[Annotated[float, Field(gt=0)]] = [0.2, 1.0, 5.0]

    @model_validator(mode="after")
    def _check(self) -> JointStage:
        for name, (lo, hi) in (self.ranges or {}).items():
            if not lo < hi:
                raise ValueError(f"ranges.{name}: low ({lo:g}) must be below high ({hi:g})")
        if self.design == "full_factorial" and self.model == "quadratic":
            raise ValueError("a two-level full factorial cannot estimate a quadratic model")
        return self


class BayesStage(_Stage):
    """Bayesian calibration from the block's stored runs (beyond the study): a GP
    surrogate per response, the posterior of the factors given the targets and their
    spreads, identifiability, Sobol' indices; optional proposed runs; a verification at
    the posterior mode. Reported beside the response-surface optimum; ``adopt = true``
    makes the posterior mode the calibrated values."""

    type: Literal["bayes"]
    stages: list[str] | None = Field(None, description=(
        "earlier stages of this block whose runs are used (default: every earlier "
        "stage that ran experiments)"))
    factors: list[str] | None = None
    responses: list[str] | None = None
    n_new: int = Field(0, ge=0, le=200)
    rounds: int = Field(1, ge=1, le=20)
    replicates: int = Field(3, ge=0)
    adopt: bool = False
    prior_bounds: Literal["plan", "runs"] | dict[str, tuple[float, float]] = "plan"
    priors: dict[str, tuple[float, float]] | None = None
    n_walkers: int = Field(32, ge=4)
    n_steps: int = Field(2000, ge=50)
    sobol_n: int = Field(4096, ge=0)
    kernel: Literal["matern52", "matern32", "rbf"] = "matern52"
    identifiability_threshold: float = Field(0.7, gt=0, le=1.5)

    @model_validator(mode="after")
    def _check(self) -> BayesStage:
        if self.n_walkers % 2:
            raise ValueError(f"n_walkers must be even (emcee's ensemble moves split the "
                             f"walkers in two halves), got {self.n_walkers}")
        n = self.sobol_n
        if n and (n < 64 or n & (n - 1)):
            raise ValueError(f"sobol_n must be 0 (no Sobol' indices) or a power of two ≥ 64, "
                             f"got {n}")
        if isinstance(self.prior_bounds, dict):
            for name, (lo, hi) in self.prior_bounds.items():
                if not lo < hi:
                    raise ValueError(f"prior_bounds.{name}: low ({lo:g}) must be below high "
                                     f"({hi:g})")
        for name, (_, sd) in (self.priors or {}).items():
            if not sd > 0:
                raise ValueError(f"priors.{name}: [mean, sd] needs sd > 0, got {sd:g}")
        return self


def _stage_tag(v: Any) -> str | None:
    if isinstance(v, dict):
        t = v.get("type")
        return "optimise" if t == "optimize" else t
    return getattr(v, "type", None)


Stage = Annotated[
    ScreeningStage | AscentStage | RsmStage | OptimiseStage | VerifyStage | JointStage
    | CheckStage | BayesStage,
    Field(discriminator="type"),
]


class CalibrationBlock(_Model):
    """One ``[[calibration]]`` block: an experiment, its responses, factors and stages."""

    name: str | None = None
    experiment: str
    settings: dict[str, Any] = {}
    quick: dict[str, Any] = {}
    response: ResponseSpec | None = None
    responses: list[ResponseSpec] = []
    factors: list[FactorSpec] = []
    fixed: dict[str, float] = {}
    use_calibrated: list[str] | Literal["all"] = []
    stages: list[Stage] = Field(min_length=1)
    max_failures: int | None = Field(None, ge=0)
    max_failure_fraction: float | None = Field(None, ge=0, le=1)

    @model_validator(mode="before")
    @classmethod
    def _normalise(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            return data
        data = dict(data)
        # factors may also be written as a table keyed by parameter path
        f = data.get("factors")
        if isinstance(f, dict):
            data["factors"] = [{"name": k, **v} if isinstance(v, dict) else {"name": k}
                               for k, v in f.items()]
        stages = data.get("stages")
        if isinstance(stages, list):
            data["stages"] = [{**s, "type": "optimise"} if isinstance(s, dict)
                              and s.get("type") == "optimize" else s for s in stages]
        return data

    @model_validator(mode="after")
    def _merge(self) -> CalibrationBlock:
        if self.response is not None:
            if self.responses:
                raise ValueError("give 'response' (one) or 'responses' (a list), not both")
            self.responses = [self.response]
            self.response = None
        return self

    @property
    def label(self) -> str:
        return self.name or self.experiment

    def factor(self, name: str) -> FactorSpec:
        for f in self.factors:
            if f.name == name:
                return f
        raise KeyError(name)

    def tie(self, params: dict[str, float]) -> dict[str, float]:
        """``params`` with every factor's ``also`` parameters set from the factor."""
        out = dict(params)
        for f in self.factors:
            if f.also and f.name in out:
                for path, mult in f.also.items():
                    out[path] = float(mult) * float(out[f.name])
        return out

    def response_spec(self, name: str) -> ResponseSpec:
        for r in self.responses:
            if r.name == name:
                return r
        raise KeyError(name)


class Plan(_Model):
    """A whole campaign plan (see the module docstring and ``docs/campaigns.md``)."""

    name: str
    description: str = ""
    preset: str = "broccoli"
    seed: int = 0
    fixed: dict[str, float] = {}
    failure_policy: FailurePolicy = FailurePolicy()
    calibration: list[CalibrationBlock] = Field(min_length=1)
    # where the plan came from (set by load_plan, not a TOML key)
    source: str = Field("", exclude=True, repr=False)
    text: str = Field("", exclude=True, repr=False)

    @field_validator("name")
    @classmethod
    def _name(cls, v: str) -> str:
        if not v.strip():
            raise ValueError("the plan needs a non-empty name")
        return v

    def block(self, name: str) -> CalibrationBlock:
        for b in self.calibration:
            if b.label == name:
                return b
        raise KeyError(name)

    def policy(self, block: CalibrationBlock, stage: _Stage) -> tuple[int | None, float | None]:
        """(max_failures, max_failure_fraction) for a stage: stage, else block, else plan.
        With nothing set anywhere: (0, None), i.e. no failure is tolerated."""
        for src in (stage, block, self.failure_policy):
            if src.max_failures is not None or src.max_failure_fraction is not None:
                return src.max_failures, src.max_failure_fraction
        return 0, None

    def preset_location(self) -> str:
        """The preset as ``load_preset`` takes it: a shipped name, or a path resolved
        relative to the plan's folder."""
        p = Path(self.preset)
        if p.suffix == ".toml" and not p.is_absolute() and self.source:
            cand = Path(self.source).parent / p
            if cand.exists():
                return str(cand.resolve())
        return str(p.resolve()) if p.suffix == ".toml" and p.exists() else self.preset


# ---- loading --------------------------------------------------------------------------
def _loc(loc: tuple, raw: Any) -> str:
    """``('calibration', 0, 'stages', 2, 'ascent', 'step')`` → readable dotted key,
    with block and stage names where the raw plan has them."""
    out, node, prev_list = "", raw, None
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
            item = node[part] if isinstance(node, list) and part < len(node) else None
            label = None
            if isinstance(item, dict):
                label = item.get("name") or (item.get("experiment") if prev_list ==
                                             "calibration" else item.get("type"))
            if isinstance(label, str):
                out += f" ({label})"
            node = item
        else:
            if prev_list == "stages" and part in STAGE_TYPES + ("optimize",) and \
                    isinstance(node, dict) and _stage_tag(node) == part:
                prev_list = None
                continue  # the discriminator's own level
            out += ("." if out else "") + str(part)
            node = node.get(part) if isinstance(node, dict) else None
            prev_list = part
    return out or "(top level)"


def _allowed(err: dict) -> str:
    ctx = err.get("ctx") or {}
    if "expected" in ctx:
        return f"; allowed: {ctx['expected']}"
    return ""


def format_validation_error(exc: ValidationError, raw: Any) -> list[str]:
    problems = []
    for err in exc.errors():
        where = _loc(err["loc"], raw)
        msg = str(err["msg"]).removeprefix("Value error, ")
        kind = err["type"]
        if kind == "extra_forbidden":
            parent = err["loc"][:-1]
            problems.append(f"{where}: unknown key (value {err['input']!r}); "
                            f"{_known_keys(parent, raw)}")
            continue
        if kind == "missing":
            problems.append(f"{where}: required key is missing")
            continue
        value = err.get("input")
        shown = "" if isinstance(value, dict | list) or kind.startswith("value_error") else \
            f" (got {value!r})"
        if kind == "union_tag_invalid":
            shown = ""
            msg = (f"stage type {err['ctx'].get('tag')!r} is not one of "
                   f"{', '.join(STAGE_TYPES)}")
        extra = "" if "Input should be" in msg else _allowed(err)
        problems.append(f"{where}: {msg}{shown}{extra}")
    return problems


class _StageList:
    """Marker: the position in a path where the stage's type tag comes next."""


def _known_keys(parent: tuple, raw: Any) -> str:
    """The keys allowed in the table at ``parent`` (from the model that validates it)."""
    children = {(Plan, "calibration"): CalibrationBlock, (Plan, "failure_policy"): FailurePolicy,
                (CalibrationBlock, "factors"): FactorSpec,
                (CalibrationBlock, "responses"): ResponseSpec,
                (CalibrationBlock, "response"): ResponseSpec,
                (CalibrationBlock, "stages"): _StageList}
    model: Any = Plan
    for part in parent:
        if isinstance(part, int):
            continue
        if model is _StageList:
            model = _STAGE_MODELS.get(part)
        else:
            model = children.get((model, part))
        if model is None:
            return ""
    if not isinstance(model, type) or not issubclass(model, BaseModel):
        return ""
    keys = [f.alias or k for k, f in model.model_fields.items() if k not in ("source", "text")]
    return "allowed keys: " + ", ".join(keys)


_STAGE_MODELS = {"screening": ScreeningStage, "ascent": AscentStage, "rsm": RsmStage,
                 "optimise": OptimiseStage, "optimize": OptimiseStage,
                 "verify": VerifyStage, "joint": JointStage, "check": CheckStage,
                 "bayes": BayesStage}


def check_bayes_stages(plan: Plan) -> list[str]:
    """Whole-plan checks of the ``bayes`` stages (names of stages, factors and responses
    they refer to, targets with spreads, prior bounds inside physical bounds)."""
    problems: list[str] = []
    for i, block in enumerate(plan.calibration):
        fnames = [f.name for f in block.factors]
        rnames = [r.name for r in block.responses]
        for j, st in enumerate(block.stages):
            if st.type != "bayes":
                continue
            where = f"calibration[{i}] ({block.label}).stages[{j}] ({st.label})"
            earlier = block.stages[:j]
            labels = [s.label for s in earlier]
            for n in st.stages or []:
                if n not in labels:
                    problems.append(f"{where}.stages: {n!r} is not an earlier stage of this "
                                    f"block; earlier stages: {', '.join(labels) or '(none)'}")
            if not any(s.type in RUN_STAGE_TYPES for s in earlier
                       if st.stages is None or s.label in st.stages):
                problems.append(f"{where}: a bayes stage needs the runs of an earlier stage "
                                "(screening, ascent, rsm, verify, joint, check or bayes) to fit "
                                "its surrogates; add one before it")
            factors = st.factors or fnames
            for n in st.factors or []:
                if n not in fnames:
                    problems.append(f"{where}.factors: {n!r} is not a factor of this block; "
                                    f"factors: {', '.join(fnames) or '(none)'}")
            if not factors:
                problems.append(f"{where}: needs at least one factor to calibrate")
            if 2 * len(factors) > st.n_walkers:
                problems.append(f"{where}.n_walkers: {st.n_walkers} walkers for "
                                f"{len(factors)} factors; emcee needs at least 2 per factor "
                                f"({2 * len(factors)})")
            for n in st.responses or []:
                if n not in rnames:
                    problems.append(f"{where}.responses: {n!r} is not a response of this "
                                    f"block; responses: {', '.join(rnames) or '(none)'}")
            chosen = [r for r in block.responses if r.name in (st.responses or rnames)]
            if not any(r.target is not None for r in chosen):
                problems.append(f"{where}: no response with a 'target' to calibrate against")
            for r in chosen:
                if r.target is not None and r.spread is None:
                    problems.append(f"{where}: response {r.name!r} has a target but no "
                                    "'spread' (the standard deviation of the measurement "
                                    "sets the likelihood's width)")
            tables = (("prior_bounds", st.prior_bounds if isinstance(st.prior_bounds, dict)
                       else {}), ("priors", st.priors or {}))
            for key, table in tables:
                for n in table:
                    if n not in factors:
                        problems.append(f"{where}.{key}: {n!r} is not a factor of this stage; "
                                        f"factors: {', '.join(factors) or '(none)'}")
            for n, (lo, hi) in (st.prior_bounds if isinstance(st.prior_bounds, dict)
                                else {}).items():
                if n in fnames:
                    plo, phi = block.factor(n).physical_bounds
                    if lo < plo or hi > phi:
                        problems.append(f"{where}.prior_bounds.{n}: [{lo:g}, {hi:g}] leaves "
                                        f"the physical bounds {_fmt_bounds((plo, phi))} of {n}")
    return problems


#: block keys that replace ``stages`` / ``factors`` when the campaign runs with --quick
QUICK_KEYS = {"quick_stages": "stages", "quick_factors": "factors"}


def plan_variant(data: dict[str, Any], quick: bool) -> dict[str, Any]:
    """The plan's standard or ``--quick`` variant (raw TOML data).

    A block may carry ``quick_stages`` and ``quick_factors``: with ``quick`` they replace
    its ``stages`` and ``factors`` (smaller designs, fewer factors: what --quick gives up
    is written in the plan); without, they are dropped. Both variants are validated."""
    blocks = data.get("calibration")
    if not isinstance(blocks, list):
        return data
    out = []
    for b in blocks:
        if isinstance(b, dict):
            b = dict(b)
            for key, target in QUICK_KEYS.items():
                if key in b:
                    alt = b.pop(key)
                    if quick:
                        b[target] = alt
        out.append(b)
    return {**data, "calibration": out}


def _validate(data: dict[str, Any], source: str, text: str) -> Plan:
    try:
        plan = Plan.model_validate({**data, "source": source, "text": text})
    except ValidationError as exc:
        raise PlanError(format_validation_error(exc, data), source) from None
    from plugdem.calibration.checks import check_plan

    problems = check_plan(plan) + check_bayes_stages(plan)
    if problems:
        raise PlanError(problems, source)
    return plan


def has_quick_variant(data: dict[str, Any]) -> bool:
    return any(isinstance(b, dict) and any(k in b for k in QUICK_KEYS)
               for b in data.get("calibration") or [])


def parse_plan(data: dict[str, Any], source: str = "plan", text: str = "",
               quick: bool = False) -> Plan:
    """Validate a plan given as a dict (parsed TOML); ``quick`` picks its --quick variant
    (:func:`plan_variant`; the other variant is validated too). Raises :class:`PlanError`."""
    if not isinstance(data, dict):
        raise PlanError([f"a plan is a TOML table, got {type(data).__name__}"], source)
    plan = _validate(plan_variant(data, quick), source, text)
    if has_quick_variant(data):
        try:
            _validate(plan_variant(data, not quick), source, text)
        except PlanError as exc:
            which = "standard" if quick else "--quick (quick_stages / quick_factors)"
            raise PlanError([f"in the {which} variant: {p}" for p in exc.problems],
                            source) from None
    return plan


def load_plan(path: str | Path, quick: bool = False) -> Plan:
    """Read and validate a plan file (its ``--quick`` variant with ``quick``). Raises
    :class:`PlanError` (a ``ValueError``)."""
    path = Path(path)
    if not path.is_file():
        raise PlanError([f"no such plan file: {path}"], str(path))
    text = path.read_text()
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise PlanError([f"not valid TOML: {exc}"], str(path)) from None
    return parse_plan(data, str(path), text, quick=quick)


def example_plans() -> dict[str, Path]:
    """Plans shipped in ``plugdem/data/plans`` by name."""
    from importlib import resources

    root = resources.files("plugdem") / "data" / "plans"
    if not root.is_dir():
        return {}
    return {p.name[:-5]: Path(str(p)) for p in sorted(root.iterdir(), key=lambda q: q.name)
            if p.name.endswith(".toml")}
