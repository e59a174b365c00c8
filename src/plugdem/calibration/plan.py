"""Campaign plans: the TOML file that says what to calibrate and how.

A plan names a preset, optional fixed parameters, and one or more ``[[calibration]]``
blocks run in order. Each block names a registered experiment and its settings, the
measured response(s) with their target and spread, the factors (dotted parameter paths
into the preset with search ranges) and the stages to run, each of a stage type registered in
:mod:`plugdem.calibration.stages` (``screening``, ``ascent``, ``rsm``, ``optimise``,
``verify``, ``joint``, ``check``, ``bayes``), whose module holds its table. Every key is
documented in ``docs/campaigns.md``.

:func:`load_plan` reads and validates a plan: first the shape of every table (pydantic,
unknown keys rejected), then the plan as a whole (names that refer to other blocks or
stages, targets inside physical bounds, designs that fit their factor count…). Every
problem is reported at once in a :class:`PlanError`, each naming the key, the value
and what is allowed.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, Field, ValidationError, field_validator, model_validator

from plugdem.calibration.checks import check_plan
from plugdem.calibration.specs import (  # noqa: F401 - re-exported: the plan's parts
    FactorSpec,
    FailurePolicy,
    PlanModel,
    ResponseSpec,
    StageSpec,
    default_param_bounds,
)
from plugdem.calibration.stages import ALIASES, STAGE_TYPES, canonical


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


def _stage_tag(v: Any) -> str | None:
    if isinstance(v, dict):
        t = v.get("type")
        return canonical(t) if isinstance(t, str) else t
    return getattr(v, "type", None)


#: a stage's table: the schema of its registered stage type, picked by its ``type``
Stage = Annotated[Union[tuple(t.schema for t in STAGE_TYPES.values())],  # noqa: UP007
                  Field(discriminator="type")]


class CalibrationBlock(PlanModel):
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
        if isinstance(stages, list):  # other spellings of a type (optimize → optimise)
            data["stages"] = [{**s, "type": ALIASES[s["type"]]} if isinstance(s, dict)
                              and s.get("type") in ALIASES else s for s in stages]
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
        """``params`` with every factor's ``also`` parameters set from the factor (each
        such factor an alias, :attr:`FactorSpec.alias`, expanded by
        :func:`plugdem.presets.expand_aliases`)."""
        from plugdem.presets import expand_aliases

        return expand_aliases(params, {f.name: f.alias for f in self.factors if f.also},
                              declared=False)

    def response_spec(self, name: str) -> ResponseSpec:
        for r in self.responses:
            if r.name == name:
                return r
        raise KeyError(name)


class Plan(PlanModel):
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

    def policy(self, block: CalibrationBlock, stage: StageSpec) -> tuple[int | None, float | None]:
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
            if prev_list == "stages" and (part in STAGE_TYPES or part in ALIASES) and \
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
            entry = STAGE_TYPES.get(canonical(part))
            model = entry.schema if entry is not None else None
        else:
            model = children.get((model, part))
        if model is None:
            return ""
    if not isinstance(model, type) or not issubclass(model, BaseModel):
        return ""
    keys = [f.alias or k for k, f in model.model_fields.items() if k not in ("source", "text")]
    return "allowed keys: " + ", ".join(keys)


#: block keys that replace ``stages`` / ``factors`` / ``fixed`` / ``responses`` when the
#: campaign runs with --quick (``quick_fixed`` also at the plan's top level)
QUICK_KEYS = {"quick_stages": "stages", "quick_factors": "factors", "quick_fixed": "fixed",
              "quick_responses": "responses"}


def plan_variant(data: dict[str, Any], quick: bool) -> dict[str, Any]:
    """The plan's standard or ``--quick`` variant (raw TOML data).

    A block may carry ``quick_stages``, ``quick_factors``, ``quick_fixed`` and
    ``quick_responses``: with ``quick`` they replace its ``stages``, ``factors``,
    ``fixed`` and ``responses`` (smaller designs, fewer factors, other fixed values, fewer
    targets: what --quick gives up is written in the plan);
    without, they are dropped. The plan's own ``quick_fixed`` replaces its ``[fixed]``
    likewise. Both variants are validated."""
    data = dict(data)
    if "quick_fixed" in data:
        alt = data.pop("quick_fixed")
        if quick:
            data["fixed"] = alt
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
    problems = check_plan(plan)
    if problems:
        raise PlanError(problems, source)
    return plan


def has_quick_variant(data: dict[str, Any]) -> bool:
    return "quick_fixed" in data or any(isinstance(b, dict) and any(k in b for k in QUICK_KEYS)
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
            which = "standard" if quick else "--quick (quick_* keys)"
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
