"""The reference study's targets and simulated results (``shared/spec/PAPER.md`` §1, §3),
set beside a campaign's own verified values.

A study quantity is matched to a campaign by **response name**: the first block (in
plan order) with a response of one of the quantity's names. Names used by one
experiment only (``peak_force_n``, …) match only in a block of that experiment. The
campaign's value is the block's verification (its last ``verify`` stage, or the
verification of an adopted ``bayes`` stage); a ``bayes`` stage's verification at its
posterior mode is listed beside it. The study's validation run of the composite
(4.45 N) is matched to a ``check`` stage that measures the yield force. A quantity that
no block calibrates but a ``check`` stage measured is reported from that run
("measured"); one no block measures is reported "not run".
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from plugdem.paper import STUDY_FIGURES
from plugdem.report.sections import measured_by


@dataclass(frozen=True)
class StudyQuantity:
    key: str
    label: str
    units: str
    target: float
    simulated: float | None
    error_percent: float | None
    names: tuple[str, ...]  # response names that match in any block
    local_names: tuple[str, ...] = ()  # names that match only in ``experiments``
    experiments: tuple[str, ...] = ()
    check: bool = False  # matched to a check stage (the validation run)
    note: str = ""


def _fig(key: str) -> tuple[float, float | None, float | None]:
    f = STUDY_FIGURES[key]
    return f.target, f.simulated, f.error_percent


# the study's numbers are plugdem.paper's; here: what each is called and matched by
STUDY = (
    StudyQuantity("root_shear", "single-root shear force", "N", *_fig("root_shear"),
                  ("root_shear_force_n", "root_shear_force_N", "root_peak_force_n"),
                  ("peak_force_n", "peak_shear_force_n", "shear_force_n", "max_force_n"),
                  ("root_shear",), note="§3.1: PB → ascent → BBD → optimum"),
    StudyQuantity("repose", "angle of repose", "deg", *_fig("repose"),
                  ("angle_of_repose_deg", "repose_angle_deg"), note="§3.2: CCD"),
    StudyQuantity("sliding", "substrate–steel sliding angle", "deg", *_fig("sliding"),
                  ("sliding_angle_deg",), note="§3.3: CCD"),
    StudyQuantity("phi", "internal friction angle φ", "deg", *_fig("phi"),
                  ("friction_angle_deg", "internal_friction_angle_deg"),
                  note="§3.4: hand iteration of bond stiffness"),
    StudyQuantity("cohesion", "cohesion c", "kPa", *_fig("cohesion"),
                  ("cohesion_kpa",), note="§3.4: not reported by the study"),
    StudyQuantity("yield", "composite yield force", "N", *_fig("yield"),
                  ("yield_force_n", "yield_force_N", "yield_limit_n"),
                  note="§3.5: steepest ascent, best run 7"),
    StudyQuantity("validation", "composite yield force, validation run", "N",
                  *_fig("validation"), ("yield_force_n", "yield_force_N", "yield_limit_n"),
                  check=True,
                  note="§3.5: a later validation run"),
)


def _names(q: StudyQuantity, experiment: str) -> set[str]:
    names = {n.lower() for n in q.names}
    if experiment in q.experiments:
        names |= {n.lower() for n in q.local_names}
    return names


def _measured(block, name: str, which) -> tuple[dict | None, str, Any]:
    """The row of response ``name`` in the block's latest stage whose section's
    ``measured`` passes ``which(measured, result)``, where it is, and that ``measured``
    (None, "", None if there is none)."""
    for st in reversed(block.stages):
        r, m = st.result, measured_by(st.type)
        if r and m is not None and which(m, r) and name in m.rows(r):
            return m.rows(r)[name], f"{block.label}/{st.label}", m
    return None, "", None


def _verification(block, name: str) -> tuple[dict | None, str]:
    row, where, m = _measured(block, name, lambda m, r: m.verifies(r))
    return row, where + (m.note if m else "")


def _at_mode(block, name: str) -> tuple[dict | None, str]:
    row, where, _ = _measured(block, name, lambda m, r: m.at_mode)
    return row, where


def match(data) -> list[dict[str, Any]]:
    """One row per study quantity (see the module docstring)."""
    rows = []
    for q in STUDY:
        row: dict[str, Any] = {"quantity": q, "status": "not run", "block": None,
                               "response": None, "plan_target": None, "measured": None,
                               "where": "", "at_mode": None, "at_mode_where": ""}
        for block in data.blocks:
            names = _names(q, block.experiment)
            if q.check:
                found = _check_run(block, names)
                if found:
                    row.update(found)
                    break
                continue
            responses = [r.name for r in block.spec.responses] if block.spec else []
            hit = next((n for n in responses if n.lower() in names), None)
            if hit is None:
                continue
            spec = block.response_spec(hit)
            row.update(block=block.label, response=hit,
                       plan_target=spec.target if spec else None)
            ver, where = _verification(block, hit)
            if ver is not None:
                row.update(status="verified", measured=ver, where=where)
            else:
                row["status"] = ("stages not finished" if any(s.row is None or
                                                              s.status != "done"
                                                              for s in block.stages)
                                 else "no verification stage")
            row["at_mode"], row["at_mode_where"] = _at_mode(block, hit)
            break
        if row["block"] is None and not q.check:  # measured by a check run only
            hit_row = _check_hit(data, q)
            if hit_row is not None:
                row.update(hit_row)
        rows.append(row)
    return rows


def _check_run(block, names: set[str]) -> dict[str, Any] | None:
    """The row fields of the block's first check run (a stage whose section's
    ``measured`` is a ``check_run``) that measured a response named in ``names``."""
    for st in block.stages:
        r, m = st.result, measured_by(st.type)
        if m is None or not m.check_run or not r:
            continue
        hit = next((n for n in m.rows(r) if n.lower() in names), None)
        if hit:
            return {"status": "measured", "block": block.label, "response": hit,
                    "measured": m.rows(r)[hit], "where": f"{block.label}/{st.label}"}
    return None


def _check_hit(data, q: StudyQuantity) -> dict[str, Any] | None:
    """The first check stage that measured one of ``q``'s responses (a block that does
    not calibrate the quantity but ran its test once)."""
    for block in data.blocks:
        found = _check_run(block, _names(q, block.experiment))
        if found:
            return {**found, "where": found["where"] + " (check run)"}
    return None


def error_vs_study(q: StudyQuantity, mean: float | None) -> float | None:
    if mean is None or not q.target:
        return None
    return 100.0 * (mean - q.target) / q.target


def errors_figure(rows: list[dict[str, Any]], tolerance_percent: float = 7.0):
    """One line per study quantity: the study's own error and plugdem's (verified, and
    at a bayes stage's posterior mode), in % of the study's target, with the ±
    ``tolerance_percent`` band; quantities this campaign did not measure say so."""
    import numpy as np

    from plugdem.report import style as S

    n = len(rows)
    with S.styled():
        fig = S.figure(9.6, 0.5 * n + 1.6)
        ax = fig.add_subplot()
        ax.axvspan(-tolerance_percent, tolerance_percent, color=S.OPTIMUM, alpha=0.08, lw=0,
                   label=f"± {tolerance_percent:g} % (engineering tolerance)")
        ax.axvline(0, color=S.MUTED, lw=1)
        labels, errs = [], [0.0]
        for i, r in enumerate(rows):
            q = r["quantity"]
            labels.append(f"{q.label}\n(target {q.target:g} {q.units})")
            y = n - 1 - i
            if q.error_percent is not None and q.simulated is not None:
                e = 100.0 * (q.simulated - q.target) / q.target
                errs.append(e)
                ax.plot([e], [y + 0.15], "s", mfc="white", mec=S.TARGET, mew=1.6, ms=8,
                        label="study's simulated value" if "s" not in _seen(ax) else None)
            else:
                ax.annotate("study: not reported", (0, y + 0.15), xytext=(6, 0),
                            textcoords="offset points", va="center", fontsize=8,
                            color=S.TARGET)
            mean = (r.get("measured") or {}).get("mean")
            e = error_vs_study(q, mean)
            if e is not None:
                errs.append(e)
                check = r["status"] == "measured"
                label = "plugdem (a check run)" if check else "plugdem (verified)"
                ax.plot([e], [y - 0.15], "o", color=S.SIM, ms=8, mfc="white" if check else S.SIM,
                        mew=1.6, label=label if label not in _labels(ax) else None)
                ax.annotate(f"{e:+.1f} %", (e, y - 0.15), xytext=(7, -3),
                            textcoords="offset points", fontsize=7.5, color=S.SIM)
            bmean = (r.get("at_mode") or {}).get("mean")
            eb = error_vs_study(q, bmean)
            if eb is not None:
                errs.append(eb)
                ax.plot([eb], [y - 0.15], "^", color=S.SECOND, ms=8,
                        label="plugdem (posterior mode)" if "^" not in _seen(ax) else None)
                if e is None:
                    ax.annotate(f"{eb:+.1f} %", (eb, y - 0.15), xytext=(7, -3),
                                textcoords="offset points", fontsize=7.5, color=S.SECOND)
            if e is None and eb is None:
                ax.annotate(f"plugdem: {r['status']}", (1.0, y), xycoords=("axes fraction",
                                                                           "data"),
                            xytext=(-4, 0), textcoords="offset points", ha="right",
                            va="center", fontsize=8, color=S.MUTED)
        span = max(tolerance_percent * 1.6, max(abs(v) for v in errs) * 1.2)
        ax.set_xlim(-span, span)
        ax.set_ylim(-0.7, n - 0.3)
        ax.set_yticks(np.arange(n)[::-1], labels, fontsize=8.5)
        ax.set_xlabel("error relative to the study's target (%)")
        ax.set_title("The study's targets: its own simulated error and this campaign's")
        fig.legend(*ax.get_legend_handles_labels(), loc="outside lower center", ncol=4,
                   fontsize=8)
    return fig


def _labels(ax) -> set[str]:
    return {str(ln.get_label()) for ln in ax.lines}


def _seen(ax) -> set[str]:
    return {ln.get_marker() for ln in ax.lines if not str(ln.get_label()).startswith("_")}
