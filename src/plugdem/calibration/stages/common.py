"""What every stage type shares: its output, the context it runs in, its entry in the
registry (:class:`StageType`), the plan check's view of it (:class:`StageCheck`), and
the helpers the stage types use (responses of records, designs, fits, replicate
statistics, the stage that feeds another).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from plugdem import doe
from plugdem.calibration.specs import ResponseSpec, StageSpec, fmt_bounds

if TYPE_CHECKING:  # annotations only: the plan imports the stage types
    from plugdem.calibration.plan import CalibrationBlock, Plan


class StageError(RuntimeError):
    """A stage cannot reach a conclusion (campaign stops with exit code 1)."""


@dataclass
class Region:
    """The active factors (doe Factors named by parameter path) and the held values of
    the block's other factors."""

    factors: list[doe.Factor]
    hold: dict[str, float] = field(default_factory=dict)

    @property
    def names(self) -> list[str]:
        return [f.name for f in self.factors]

    def to_dict(self) -> dict[str, Any]:
        return {"factors": [{"name": f.name, "low": f.low, "high": f.high, "units": f.units,
                             "log": f.log, "centre": f.centre} for f in self.factors],
                "hold": dict(self.hold)}


@dataclass
class StageOutput:
    """What a stage concluded (``result`` is the JSON stored in the ``stages`` table)."""

    type: str
    result: dict[str, Any]
    region: Region | None = None
    models: dict[str, doe.ResponseSurface] = field(default_factory=dict)
    point: dict[str, float] | None = None  # active factors' values (actual units)
    method: str = ""  # how the point was chosen, for the calibrated preset
    passed: bool | None = None  # verify/check against a tolerance (None: not checked)
    adopt: bool = False  # joint, bayes: the point replaces the calibrated values
    files: dict[str, str] = field(default_factory=dict)  # artefacts (absolute paths)


class StageContext(Protocol):
    plan: Plan
    block: CalibrationBlock
    quick: bool
    outputs: dict[str, StageOutput]

    def params(self, hold: dict[str, float], values: dict[str, float]) -> dict[str, float]:
        ...

    def run(self, stage, points: Sequence[dict[str, float]], start_index: int = 0,
            configs: Sequence[Any] | None = None) -> list:
        ...

    def seed(self, *labels: object) -> int:
        ...

    def block_params(self, label: str) -> dict[str, float]:
        ...

    def config_of(self, label: str) -> Any:
        ...

    def calibrated_value(self, param: str) -> float | None:
        ...

    def stage_records(self, labels: Sequence[str]) -> list:
        """The stored runs of earlier stages of this block (bayes stage)."""
        ...

    def artefact_dir(self, stage_label: str):
        """A folder of the campaign for this stage's files (bayes stage)."""
        ...


# ---- helpers --------------------------------------------------------------------------
def response_values(records, name: str) -> tuple[np.ndarray, np.ndarray]:
    """(mask of runs that finished and report ``name``, values) for a list of records."""
    ok = np.array([r.done and r.responses is not None and name in r.responses
                   for r in records], dtype=bool)
    y = np.array([r.responses[name] if m else math.nan for r, m in zip(records, ok,
                                                                        strict=True)])
    return ok, y


def need_responses(records, name: str, at_least: int, what: str) -> tuple[np.ndarray, np.ndarray]:
    ok, y = response_values(records, name)
    if ok.sum() < at_least:
        missing = [r for r in records if r.done and (not r.responses or name not in r.responses)]
        extra = (f"; finished runs do not report {name!r} (they report "
                 f"{sorted(missing[0].responses or {})})") if missing else ""
        raise StageError(f"{what}: only {int(ok.sum())} of {len(records)} runs gave "
                         f"{name!r}, at least {at_least} are needed{extra}")
    return ok, y


def block_factors(block: CalibrationBlock) -> list[doe.Factor]:
    return [f.to_factor() for f in block.factors]


def centre_hold(block: CalibrationBlock, active: Sequence[str],
                 hold: dict[str, float] | None = None) -> dict[str, float]:
    out = dict(hold or {})
    for f in block.factors:
        if f.name not in active and f.name not in out:
            out[f.name] = float(f.to_factor().centre)
    for n in active:
        out.pop(n, None)
    return out


def design_points(design: doe.Design) -> list[dict[str, float]]:
    names = design.names
    return [{n: float(v) for n, v in zip(names, row, strict=True)}
            for row in design.to_actual()]


def check_design_bounds(block: CalibrationBlock, design: doe.Design, where: str) -> None:
    """Stop before running design points that leave a parameter's physical bounds."""
    actual = design.to_actual()
    for j, f in enumerate(design.factors):
        try:
            lo, hi = block.factor(f.name).physical_bounds
        except KeyError:
            continue
        col = actual[:, j]
        if col.min() < lo or col.max() > hi:
            bad = col.min() if col.min() < lo else col.max()
            raise StageError(
                f"{where}: the {design.kind} puts {f.name} at {bad:g}, outside its physical "
                f"bounds [{lo:g}, {hi:g}] (range {f.low:g} to {f.high:g}); use alpha = "
                "'face' or 'inscribed', narrow the range, or set the factor's 'bounds'")


def response_design(kind: str, factors: list[doe.Factor], *, alpha="rotatable",
                     fraction: int = 0, centre_points: int | None = None) -> doe.Design:
    if kind == "box_behnken":
        return doe.box_behnken(factors, centre_points=centre_points)
    if kind == "central_composite":
        return doe.central_composite(factors, alpha=alpha, fraction=fraction,
                                     centre_points=6 if centre_points is None else centre_points)
    return doe.full_factorial(factors, centre_points=3 if centre_points is None else centre_points)


def model_json(rs: doe.ResponseSurface) -> dict[str, Any]:
    d = rs.summary_dict()
    d["equation_coded"] = rs.equation("coded")
    d["equation_actual"] = rs.equation("actual")
    return d


def fit_model(model: str, factors: list[doe.Factor], x: np.ndarray, y: np.ndarray,
         name: str, where: str) -> doe.ResponseSurface:
    try:
        return doe.ResponseSurface(model, factors=factors).fit(x, y, response_name=name)
    except doe.DoeInputError as exc:
        raise StageError(f"{where}: cannot fit a {model} model for {name}: {exc}") from None


def design_json(design: doe.Design) -> dict[str, Any]:
    return {"kind": design.kind, "summary": design.summary(),
            "description": doe.describe(design.coded, names=design.names).label,
            "factors": design.names, "n_runs": design.n_runs,
            "point_types": list(design.point_types), "coded": design.coded.tolist(),
            "details": {k: v for k, v in design.details.items()
                        if isinstance(v, int | float | str | list)}}


def runs_json(records) -> list[dict[str, Any]]:
    return [{"point": r.point, "key": r.key, "status": r.status, "seed": r.seed,
             "responses": r.responses} for r in records]


def source_output(ctx: StageContext, stage, kinds: tuple[str, ...]) -> StageOutput | None:
    """The output of the stage feeding ``stage`` (:func:`source_stage`) if it is one of
    ``kinds``."""
    index = next(i for i, s in enumerate(ctx.block.stages) if s is stage)
    j = source_stage(ctx.block, index)
    if j is None:
        return None
    out = ctx.outputs.get(ctx.block.stages[j].label)
    if out is None or out.type not in kinds:
        return None
    return out


def response_target(ctx: StageContext, name: str | None) -> ResponseSpec:
    spec = ctx.block.response_spec(name) if name else ctx.block.responses[0]
    return spec


def target_goal(spec: ResponseSpec, limits_spreads: float | None = None) -> doe.Goal:
    lo = hi = None
    if limits_spreads and spec.spread:
        lo = spec.target - limits_spreads * spec.spread
        hi = spec.target + limits_spreads * spec.spread
    return doe.Goal("target", float(spec.target), lo, hi, importance=spec.importance)



def replicate_stats(spec_target: float | None, spread: float | None, values: np.ndarray
                     ) -> dict[str, Any]:
    n = int(values.size)
    mean = float(values.mean()) if n else math.nan
    sd = float(values.std(ddof=1)) if n > 1 else math.nan
    out = {"n": n, "values": values.tolist(), "mean": mean, "std": sd,
           "target": spec_target, "spread": spread}
    if spec_target is not None and n:
        out["error"] = mean - spec_target
        out["relative_error_percent"] = (100 * (mean - spec_target) / spec_target
                                         if spec_target else None)
        out["error_spreads"] = (mean - spec_target) / spread if spread else None
    return out


# ---- the stage that feeds another -----------------------------------------------------
def source_stage(block: CalibrationBlock, index: int) -> int | None:
    """Index of the stage feeding stage ``index``: its ``from``, else the latest earlier
    stage of a type that can feed it (its schema's ``sources``); None if there is none."""
    stage = block.stages[index]
    kinds = type(stage).sources
    wanted = getattr(stage, "from_", None)
    for j in range(index - 1, -1, -1):
        s = block.stages[j]
        if wanted is not None:
            if s.label == wanted:
                return j
        elif s.type in kinds:
            return j
    return None


def design_fits(design: str, k: int) -> str | None:
    """Why a response-surface design cannot take ``k`` factors (None: it can)."""
    if design == "box_behnken" and not 3 <= k <= 7:
        return f"box_behnken needs 3 to 7 factors, this stage has {k}"
    if design == "central_composite" and k < 2:
        return f"central_composite needs at least 2 factors, this stage has {k}"
    return None


# ---- the plan check of one stage ------------------------------------------------------
@dataclass
class StageCheck:
    """What a stage type's ``check`` sees of the plan: the stage at ``index`` of block
    ``block_index``, ``where`` to name it in a problem, the responses the block's
    experiment declares (name → unit), and the list the problems go to."""

    plan: Plan
    block_index: int
    block: CalibrationBlock
    index: int
    where: str
    declared: dict[str, str]
    problems: list[str] = field(default_factory=list)

    @property
    def stage(self) -> StageSpec:
        return self.block.stages[self.index]

    @property
    def fnames(self) -> list[str]:
        return [f.name for f in self.block.factors]

    @property
    def rnames(self) -> list[str]:
        return [r.name for r in self.block.responses]

    @property
    def targets(self) -> set[str]:
        return {r.name for r in self.block.responses if r.target is not None}

    @property
    def earlier(self) -> list[str]:
        return [s.label for s in self.block.stages[: self.index]]

    @property
    def first_response(self) -> str | None:
        return self.block.responses[0].name if self.block.responses else None

    def add(self, problem: str) -> None:
        """Record a problem of this stage: ``problem`` follows ``where``."""
        self.problems.append(f"{self.where}{problem}")

    def need_response(self, key: str, name: str | None, target: bool) -> None:
        if name is None:
            return
        if name not in self.rnames:
            self.add(f".{key}: {name!r} is not a response of this block; "
                     f"responses: {', '.join(self.rnames) or '(none)'}")
        elif target and name not in self.targets:
            self.add(f".{key}: response {name!r} needs a 'target' for this stage")

    def need_factors(self, key: str, names, allowed: list[str]) -> None:
        for n in names or []:
            if n not in allowed:
                self.add(f".{key}: {n!r} is not a factor of this block; factors: "
                         f"{', '.join(allowed) or '(none)'}")

    def need_source(self, missing: str | None = None) -> int | None:
        """The stage feeding this one (:func:`source_stage`); a ``from`` naming no earlier
        stage, or one of a type that cannot feed this one, is a problem, and so is no
        source at all (no ``from`` either) when ``missing`` says what the stage needs
        (``": verify needs … before it"``)."""
        st, block = self.stage, self.block
        kinds = type(st).sources
        wanted = getattr(st, "from_", None)
        src = source_stage(block, self.index)
        if wanted is not None and src is None:
            self.add(f".from: no earlier stage named {wanted!r}; earlier stages: "
                     f"{', '.join(self.earlier) or '(none)'}")
        elif wanted is not None and block.stages[src].type not in kinds:
            self.add(f".from: {wanted!r} is a {block.stages[src].type} stage; a "
                     f"{st.type} stage takes its input from {' or '.join(kinds)}")
        elif missing is not None and src is None and wanted is None:
            self.add(missing)
        return src

    def check_ranges(self, key: str, ranges, specs) -> None:
        for n, (lo, hi) in (ranges or {}).items():
            f = next((s for s in specs if s.name == n), None)
            if f is None:
                continue
            plo, phi = f.physical_bounds
            if lo < plo or hi > phi:
                self.add(f".{key}.{n}: [{lo:g}, {hi:g}] leaves the physical bounds "
                         f"{fmt_bounds((plo, phi))} of {n}")
            if f.log and lo <= 0:
                self.add(f".{key}.{n}: {n} is on a log scale; low must be > 0")


# ---- the registry's entry -------------------------------------------------------------
#: how a stage's point enters its block's calibrated values (:attr:`StageType.point`)
POINT_NONE = "none"              # it gives none
POINT_CALIBRATED = "calibrated"  # it is the block's calibrated point; an adopted posterior
#                                  mode before it no longer counts
POINT_IF_ADOPTED = "if adopted"  # the same, when the stage adopts it (``out.adopt``)
POINT_VERIFIED = "verified"      # the point it verified: still the block's calibrated point,
#                                  credited to the stage that chose it; an adopted posterior
#                                  mode stays
POINT_POSTERIOR = "posterior"    # when adopted, its values replace the calibrated values of
#                                  its factors (the block's point is kept for the others)


def its_result(out: StageOutput, current: dict[str, Any] | None) -> dict[str, Any]:
    """A :attr:`StageType.verification` hook: the stage's result is the block's
    verification (whatever came before)."""
    return out.result


@dataclass(frozen=True)
class StageType:
    """One stage type, as its module registers it (``STAGE = StageType(...)``).

    ``schema``: the pydantic model of its plan table (a :class:`StageSpec` with
    ``type: Literal[name]``); ``check(c: StageCheck)``: the whole-plan checks of one such
    stage, problems added to ``c``; ``run(stage, ctx, hold, point) -> StageOutput``: the
    stage itself (``hold``: the values the latest region holds its inactive factors at;
    ``point``: the block's calibrated point so far, or None); ``line(out)``: the one-line
    summary printed when it finishes; ``order``: its place in listings; ``aliases``:
    other spellings of ``name`` a plan may use.

    What the campaign does with its output beyond storing it (nothing, by default):
    ``holds``: its region's held values become the block's ``hold`` for the stages after
    it; ``point``: how its point enters the block's calibrated values (``POINT_*``);
    ``verification(out, current)``: the block's verification after it (``current``: the
    one before; :func:`its_result`: its own result); ``summary(out)``: what the block's
    outcome (and ``summary.json``, under the type's name) keeps of it. A stage's
    ``out.passed`` (when not None) always joins the block's pass."""

    name: str
    schema: type[StageSpec]
    run: Callable[[Any, StageContext, dict[str, float], dict[str, float] | None],
                  StageOutput]
    check: Callable[[StageCheck], None]
    line: Callable[[StageOutput], str]
    order: int
    aliases: tuple[str, ...] = ()
    holds: bool = False
    point: str = POINT_NONE
    verification: Callable[[StageOutput, dict[str, Any] | None],
                           dict[str, Any] | None] | None = None
    summary: Callable[[StageOutput], dict[str, Any]] | None = None
