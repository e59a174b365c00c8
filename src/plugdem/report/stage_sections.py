"""One report section per stage of a block, and the block's virtual-test figures.
Called by :mod:`plugdem.report.build`; each stage type's section is registered in
:mod:`plugdem.report.sections` under the stage type's name."""

from __future__ import annotations

from plugdem.report import html as H
from plugdem.report.data import BlockInfo, StageInfo
from plugdem.report.sections import MEASURED, measured_by, section_for


def render_stage(b, blk: BlockInfo, st: StageInfo) -> None:
    section = section_for(st.type)
    title = f"{blk.label} / {st.label} ({section.title if section else st.type})"
    b.section(title, 3, sid=f"{blk.label}-{st.label}", status=st.status, block=blk.label,
              stage=st.label, type_=st.type, badge=True)
    try:
        if st.row is None:
            b.add(H.note("not run: the campaign has not reached this stage.", "missing"))
        elif st.status != "done" or st.result is None:
            b.add(H.note(f"{st.status}: {st.row.get('message') or 'no result stored'}",
                         "bad" if st.status in ("failed", "stopped") else "warn"))
        else:
            if section is None:
                raise LookupError(f"no report section for stage type {st.type!r} "
                                  "(plugdem.report.sections)")
            section.render(b, blk, st, st.result)
    except Exception as exc:  # noqa: BLE001 - the rest of the report must still come out
        b.warn(f"{blk.label}/{st.label}: {type(exc).__name__}: {exc}")
        b.add(H.note(f"This section could not be written ({type(exc).__name__}: {exc}).",
                     "bad"))
    b.end()


# ---- the virtual test -----------------------------------------------------------------
def representative_records(data, block) -> tuple[list, str]:
    """The runs whose curves stand for a block: the replicates of its latest stage of the
    lowest ``rank`` that measured something with finished runs (the sections'
    :class:`~plugdem.report.sections.Measured`: a verify stage, else a bayes stage's
    verification, else a check), else its last finished runs."""
    for rank in sorted({m.rank for m in MEASURED.values()}):
        for st in reversed(block.stages):
            m = measured_by(st.type)
            if m is None or m.rank != rank or not st.result or not st.result.get("runs"):
                continue
            recs = m.replicates(data.records(st.result), st.result)
            recs = [r for r in recs if r is not None and r.done]
            if recs:
                return recs, f"{st.type} stage {st.label!r}"
    recs = [r for r in data.runs if r.block == block.label and r.done]
    return recs[-3:], "last finished runs of the block"


def render_experiment(b, blk: BlockInfo) -> None:
    from plugdem.report import experiment_figures as E

    b.section(f"{blk.label}: the virtual test ({blk.experiment})", 3,
              sid=f"{blk.label}-experiment", block=blk.label, type_="experiment")
    try:
        records, source = representative_records(b.data, blk)
        runs = E.load_runs(b.data, records)
        if not runs:
            b.add(H.note("not run: no finished run of this block", "missing"))
            b.sections[-1].status = "not run"
            b.end()
            return
        b.add(H.note(f"Curves of {len(runs)} run(s) from the {source} "
                     f"({', '.join(r.label for r in runs)}); curves stored: "
                     f"{', '.join(E.curve_names(runs)) or 'none'}."))
        notes = []
        for spec in E.specs_for(blk.experiment):
            stem = b.fig_dir / f"{b.sections[-1].id}-{spec.name}"
            try:
                obj = E.draw(spec, runs, stem)
            except Exception as exc:  # noqa: BLE001 - drawn as a note by b.figure
                obj = exc
            if obj is None:
                if E.expected(spec, blk.experiment):
                    notes.append(E.describe_missing(spec))
                continue
            b.add(b.figure(spec.name, lambda obj=obj: _raise_or(obj), _caption(spec),
                           svg=not isinstance(spec, E.PileSpec), kind=spec.name))
            if isinstance(obj, E.ArtefactImage):
                notes.append(f"{spec.name}: the runs lack its curves ({E.looked_for(spec)}); "
                             "shown is the run's own figure")
        for m in notes:
            b.add(H.note(m, "missing"))
        if blk.experiment not in E.EXPERIMENT_FIGURES:
            b.add(H.note(f"no figure mapping for experiment {blk.experiment!r} "
                         "(plugdem.report.experiment_figures.EXPERIMENT_FIGURES)", "missing"))
    except Exception as exc:  # noqa: BLE001
        b.warn(f"{blk.label} experiment figures: {type(exc).__name__}: {exc}")
        b.add(H.note(f"The test figures could not be drawn ({type(exc).__name__}: {exc}).",
                     "bad"))
    b.end()


def _raise_or(obj):
    if isinstance(obj, Exception):
        raise obj
    return obj


def _caption(spec) -> str:
    return getattr(spec, "caption", "") or getattr(spec, "title", "")
