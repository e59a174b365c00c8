"""The transplant test's figure: side views at insertion, extraction and release, and
the force curves (force–time, force–displacement) of the needles."""

from __future__ import annotations

import numpy as np

from plugdem.experiments.transplant_rig import PHASES

_SUBSTRATE = "#9c6b3c"
_ROOT = "#f2f2e6"
_NEEDLE = "#4a5a6a"


def _side_view(ax, curves, name, cell, title, zmax):
    x = curves[f"snap_{name}_positions"]
    r = curves[f"snap_{name}_radii"]
    root = curves[f"snap_{name}_is_root"]
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle, Polygon

    order = np.argsort(x[:, 1])  # far (−y) first: the near side covers it
    circles = [Circle((x[i, 0] * 1e3, x[i, 2] * 1e3), r[i] * 1e3) for i in order]
    colours = [_ROOT if root[i] else _SUBSTRATE for i in order]
    ax.add_collection(PatchCollection(circles, facecolor=colours, edgecolor="0.25",
                                      linewidth=0.15))
    t, b, d = (cell[k] * 1e3 for k in ("top_side", "bottom_side", "depth"))
    ax.plot([-t / 2, -b / 2, b / 2, t / 2], [d, 0, 0, d], color="0.35", lw=1.2)
    ax.plot([-t / 2 - 3, -t / 2], [d, d], color="0.35", lw=1.2)
    ax.plot([t / 2, t / 2 + 3], [d, d], color="0.35", lw=1.2)
    needles = curves[f"snap_{name}_needles"]
    for tip, top in needles:
        ax.plot([tip[0] * 1e3, top[0] * 1e3], [tip[2] * 1e3, top[2] * 1e3], color=_NEEDLE,
                lw=2.2, solid_capstyle="butt")
    lift = float(curves[f"snap_{name}_ejector_lift_m"])
    if lift > 0:
        ax.add_patch(Polygon([[-2, -10], [2, -10], [2, lift * 1e3 - 1], [-2, lift * 1e3 - 1]],
                             closed=True, color=_NEEDLE))
    ax.set_xlim(-30, 30)
    ax.set_ylim(-8, zmax)
    ax.set_aspect("equal")
    ax.set_title(f"{title} (t = {float(curves[f'snap_{name}_time_s']) * 1e3:.0f} ms)",
                 fontsize=9)
    ax.set_xlabel("x (mm)")


def plot_transplant(curves, cell, settings, info, path) -> str:
    """Write the figure to ``path`` (PNG); returns the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(11, 8.2), dpi=110)
    gs = fig.add_gridspec(2, 3, height_ratios=[1.35, 1.0], hspace=0.35, wspace=0.3)
    zmax = max(float(np.max(curves["snap_extracted_positions"][:, 2])) * 1e3 + 30, 80)
    for k, (name, title) in enumerate((("gripped", "inserted"), ("extracted", "extracted"),
                                        ("released", "released"))):
        ax = fig.add_subplot(gs[0, k])
        _side_view(ax, curves, name, cell, title, zmax)
        if k == 0:
            ax.set_ylabel("z (mm)")
    t = curves["time_s"] * 1e3
    phase = curves["phase"]
    ax = fig.add_subplot(gs[1, 0:2])
    nf = curves["needle_vertical_force_n"]
    for k in range(nf.shape[1]):
        ax.plot(t, nf[:, k], lw=0.5, alpha=0.6, label=f"needle {k + 1}")
    ax.plot(t, curves["total_vertical_force_filtered_n"], color="k", lw=1.3,
            label="total (filtered)")
    ax.plot(t, curves["total_horizontal_force_n"], color="C3", lw=0.6, alpha=0.7,
            label="total horizontal")
    for p in ("clamp", "push", "extraction", "hold", "release"):
        sel = np.flatnonzero(phase == PHASES.index(p))
        if sel.size:
            ax.axvline(t[sel[0]], color="0.7", lw=0.6, ls="--")
            ax.text(t[sel[0]], 1.0, f" {p}", transform=ax.get_xaxis_transform(),
                    fontsize=7, va="top", color="0.4")
    ax.set_xlabel("time since the needles started (ms)")
    ax.set_ylabel("vertical force on the needles (N, + up)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=3, loc="lower left")
    ax2 = fig.add_subplot(gs[1, 2])
    ins = phase == PHASES.index("insertion")
    ext = phase == PHASES.index("extraction")
    vf = curves["total_vertical_force_filtered_n"]
    ax2.plot(curves["insertion_travel_mm"][ins], vf[ins], color="C0",
             label="insertion: push vs travel")
    ax2.plot(curves["lift_mm"][ext], -vf[ext], color="C1", label="extraction: pull vs rise")
    w = info.get("carried_weight_n")
    if w:
        ax2.axhline(w, color="C1", ls=":", lw=0.8, label=f"carried weight {w:.3f} N")
    ax2.set_xlabel("needle travel / gripper rise (mm)")
    ax2.set_ylabel("force (N, filtered)")
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=7)
    s = settings
    fig.suptitle(f"transplant: {s.n_needles} needles Ø{s.needle_diameter_m * 1e3:g} mm, "
                 f"{s.insertion_angle_deg:g}°, {s.insertion_depth_m * 1e3:g} mm deep, "
                 f"in at {s.insertion_speed_m_s:g} m/s, out at {s.extraction_speed_m_s:g} m/s"
                 f" — integrity {info.get('integrity_percent', float('nan')):.1f} %",
                 fontsize=10)
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)
    return str(path)
