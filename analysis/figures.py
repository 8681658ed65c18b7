"""One function per figure; each takes data frames or arrays and returns a matplotlib Figure.

fig1_order_parameters   phi_o, phi_r, phi_a vs revolutions (quarter-revolution running means)
fig_bed_views           top, side (along the axis), bottom and front views of one snapshot (figs 2, 3)
fig4_front_views        front views of consecutive snapshots (a fast oscillation)
fig5_dissipation        dissipation by collision class and total
fig5_wall_dissipation   particle-wall dissipation split into cylinder and end walls, by species
fig6_power              power delivered by the cylinder and the end walls, by species, and total
fig6_wall_contacts      fraction of each species touching the cylinder, and the cylinder's power per species
fig_repose_profile      angle of repose along the axis
fig_space_time          the large-particle fraction along the axis against revolution (whole bed, surface)
fig1_seed_band, fig_energy_seed_means, fig_repose_side_by_side, fig_timeline,
fig_space_time_side_by_side
                        the report's figures over runs and drums (analysis/reproduction.py)
mark_timeline           the run's timeline (analysis/timeline.py) marked on any of the axes above,
timeline_key            with its key beside them (TIMELINE_MARKS: each mark's meaning and style)
scale_to_run            an energy axis scaled to the run after its spin-up (the spin-up clipped)

save(fig, path) writes any of them (and the comparison and reproduction figures) as an 8-bit
palette PNG.
"""
import io
import os
import sys
import textwrap

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.collections import EllipseCollection  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from PIL import Image  # noqa: E402  (matplotlib's own dependency)

from analysis import energy, repose, timeline  # noqa: E402
from yade_scripts import layout  # noqa: E402

# The figures, each file named here only (report.py and reproduction.py write them, a claim's row
# points to one by its kind): a run's, in its figures/ folder, kind -> file
RUN_FIGURES = {
    "order_parameters": "fig1_order_parameters.png",   # fig1_order_parameters
    "bed_views": "fig2_bed_views.png",                 # fig_bed_views, the last snapshot
    "bed_views_min_phi_o": "fig2_bed_views_min_phi_o.png",  # fig_bed_views at phi_o's lowest
    "front_views": "fig4_front_views.png",             # fig4_front_views
    "dissipation": "fig5_dissipation.png",             # fig5_dissipation
    "wall_dissipation": "fig5_wall_dissipation.png",   # fig5_wall_dissipation
    "power": "fig6_power.png",                         # fig6_power
    "wall_contacts": "fig6_wall_contacts.png",         # fig6_wall_contacts
    "space_time": "fig_space_time.png",                # fig_space_time
    "repose_profile": "fig_repose_profile.png",        # fig_repose_profile
}
# the report's, in results/reproduction/ ({study}: a study's, over its seeds), kind -> file
REPORT_FIGURES = {
    "order_parameters": "fig1_{study}.png",     # fig1_seed_band
    "dissipation": "fig5_{study}.png",          # fig_energy_seed_means
    "power": "fig6_{study}.png",                # fig_energy_seed_means
    "timeline": "timeline_{study}.png",         # fig_timeline
    "space_time": "space_time.png",             # fig_space_time_side_by_side
    "repose_profile": "repose_profiles.png",    # fig_repose_side_by_side
}


def report_figure(kind, study=""):
    """The file name of one of the report's figures (REPORT_FIGURES)."""
    return REPORT_FIGURES[kind].format(study=study)


SPECIES_COLOURS = {0: "#9be39b", 1: "#8b1a1a"}  # small: light green, large: dark red (as in the paper)
SPECIES_NAMES = dict(enumerate(layout.SPECIES))
DPI = 110
PALETTE_COLOURS = 256


def clipped_texts(fig, dpi=DPI, margin_px=3.0):
    """The texts of a figure (titles, axis labels, legends, tick labels) that run past its edge or
    touch it (closer than margin_px) when drawn at dpi, as strings: tight_layout cannot shorten a
    label longer than its axis."""
    old_dpi = fig.dpi
    fig.set_dpi(dpi)  # text positions in pixels are those of this drawing
    try:
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        edge = fig.bbox

        def outside(box):
            return box is not None and (box.x0 < edge.x0 + margin_px or box.y0 < edge.y0 + margin_px
                                        or box.x1 > edge.x1 - margin_px or box.y1 > edge.y1 - margin_px)

        ticks, out = set(), []
        for ax in fig.axes:
            for axis in (ax.xaxis, ax.yaxis):
                for tick in axis.get_major_ticks() + axis.get_minor_ticks():
                    ticks.update((tick.label1, tick.label2))
                if outside(axis.get_tightbbox(renderer)) and not outside(axis.label.get_window_extent(renderer)):
                    out.append(f"the {axis.axis_name} tick labels of {ax.get_title() or 'an axes'}")
        for text in fig.findobj(matplotlib.text.Text):
            if (text not in ticks and text.get_visible() and text.get_text().strip()
                    and outside(text.get_window_extent(renderer))):
                out.append(text.get_text())
        return out
    finally:
        fig.set_dpi(old_dpi)


def fitted_title(fig, text, fontsize=9, share=0.92):
    """text wrapped to lines that fit share of the figure's width (about 0.6 em per character)."""
    chars = int(share * fig.get_figwidth() * 72 / (0.6 * fontsize))
    return "\n".join(textwrap.wrap(text, max(chars, 20)))


def save(fig, path, dpi=DPI):
    """Write a figure as a PNG of PALETTE_COLOURS colours (median cut: the same bytes for the same
    figure) and close it. A third of the size of matplotlib's RGBA PNG, with no visible change:
    a long run's figures are redrawn at every commit, and each version stays in the history.
    A text the figure's edge cuts is named on stderr (the figure is still written)."""
    for text in clipped_texts(fig, dpi):
        print(f"{os.path.basename(path)}: the text {text!r} runs past the figure's edge", file=sys.stderr)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    plt.close(fig)
    buf.seek(0)
    with Image.open(buf) as im:
        img = im.convert("RGB").quantize(colors=PALETTE_COLOURS)
    layout.atomic_write(path, lambda tmp: img.save(tmp, format="PNG", optimize=True))


# The marks of a run's timeline (mark_timeline): name -> (what it marks, how it is drawn); the key
# beside the axes (timeline_key) names those a figure shows
TIMELINE_MARKS = {
    "spin_up": ("end of the spin-up", dict(color="0.5", lw=0.8, ls=":")),
    "radial": ("phi_r's first minimum", dict(color="C1", lw=0.8, ls=":")),
    "radial_lowest": ("phi_r's lowest, no rise from it (no first minimum)", dict(color="C1", lw=0.8, ls=(0, (1, 4)))),
    "minimum": ("common minimum of phi_o, phi_a (+- shaded)", dict(color="k", lw=1.0)),
    "rise": ("its fast rise", dict(hatch="//", ec="0.7", fill=False)),
    "plateau_end": ("the quasi-plateau ends (the fall)", dict(color="k", lw=0.8, ls="-.")),
    "relaxation": ("the dissipation leaves its early level", dict(color="C4", lw=0.8, ls="--")),
    "rise_again": ("the dissipation rises again", dict(color="C4", lw=0.8, ls="-.")),
    "final": ("the final state", dict(color="0.5", alpha=0.15)),
}


def timeline_marks(tl):
    """[(mark name, from_rev, to_rev)] of a timeline dict (to_rev None: a line), in TIMELINE_MARKS'
    order; [] without a timeline."""
    if not tl:
        return []
    out = []
    if tl.get("spin_up"):
        out.append(("spin_up", tl["spin_up"]["rev"], None))
    if tl.get("radial"):
        out.append(("radial" if tl["radial"]["confirmed"] else "radial_lowest", tl["radial"]["rev"], None))
    for c in tl.get("cycles") or []:
        out.append(("minimum", c["rev"], None))
        out.append(("rise", c["rise"]["from_rev"], c["rise"]["to_rev"]))
        if (c["rise"].get("plateau") or {}).get("ended"):
            out.append(("plateau_end", c["rise"]["plateau"]["to_rev"], None))
    rel = tl.get("relaxation") or {}
    if rel.get("rev") is not None:
        out.append(("relaxation", rel["rev"], None))
        if (rel.get("rise") or {}).get("reached"):
            out.append(("rise_again", rel["rise"]["rev"], None))
    fin = tl.get("final") or {}
    if fin.get("reached"):
        out.append(("final", fin["from_rev"], fin["to_rev"]))
    order = list(TIMELINE_MARKS)
    return sorted(out, key=lambda m: order.index(m[0]))


def mark_timeline(axes, tl):
    """On each of axes (against revolutions) the marks of the timeline (TIMELINE_MARKS: the end of
    the spin-up, phi_r's first minimum, each common minimum +- its uncertainty and its rise, the end
    of its quasi-plateau, the dissipation's relaxation and its rise again, the final state). tl: a
    timeline dict, or None (nothing marked)."""
    cycles = (tl or {}).get("cycles") or []
    for ax in np.atleast_1d(axes):
        for name, lo, hi in timeline_marks(tl):
            style = TIMELINE_MARKS[name][1]
            if hi is not None:
                ax.axvspan(lo, hi, lw=0, **style)
            else:
                ax.axvline(lo, **style)
        for c in cycles:
            ax.axvspan(c["rev"] - c["uncertainty"], c["rev"] + c["uncertainty"], color="k", alpha=0.08, lw=0)


def timeline_key(ax, tl):
    """The key of the timeline's marks this figure shows, beside ax (right of it); none without a
    timeline. Returns the legend, or None."""
    from matplotlib.patches import Patch

    names = list(dict.fromkeys(name for name, _, _ in timeline_marks(tl)))
    if not names:
        return None
    handles = []
    for name in names:
        label, style = TIMELINE_MARKS[name]
        if name in ("rise", "final"):
            handles.append(Patch(label=label, **style))
        else:
            handles.append(Line2D([], [], label=label, **style))
    return ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7,
                     title="the run's timeline", title_fontsize=7, frameon=False)


def fit_ylim(ax, values, margin=0.1):
    """ax's y range fitted to the finite values, widened by margin of their span on each side;
    (low, high) as set, or None when there is no finite value."""
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    if not len(values):
        return None
    lo, hi = float(values.min()), float(values.max())
    pad = margin * (hi - lo) if hi > lo else 0.05 * abs(hi) or 1.0
    ax.set_ylim(lo - pad, hi + pad)
    return lo - pad, hi + pad


def scale_lines_after(ax, from_rev=1.0, margin=0.1):
    """The y range of ax fitted to its plotted lines after from_rev (revolutions on x): an energy
    axis over several runs, the spin-up clipped (and said so)."""
    ys = [np.asarray(line.get_ydata(), dtype=float)[np.asarray(line.get_xdata(), dtype=float) >= from_rev]
          for line in ax.get_lines()]
    if fit_ylim(ax, np.concatenate(ys) if ys else [], margin) is None:
        return
    ax.text(0.01, 0.02, f"spin-up (rev < {from_rev:g}) clipped", transform=ax.transAxes, fontsize=7, color="0.4")


def scale_to_run(ax, table, columns, tl=None, margin=0.1):
    """The y range of ax fitted to columns of table after the spin-up (the timeline's end of it,
    else rev 1), so that a change of a few per cent after it shows; the spin-up's values outside
    that range are clipped, and said so on the axes."""
    start = ((tl or {}).get("spin_up") or {}).get("rev", 1.0)
    columns = [c for c in columns if c in table]
    limits = fit_ylim(ax, table.loc[table["rev"] >= start, columns].to_numpy(dtype=float).ravel(), margin)
    if limits is None:
        return
    before = table.loc[table["rev"] < start, columns].to_numpy(dtype=float)
    if np.any((before < limits[0]) | (before > limits[1])):
        ax.text(0.01, 0.02, f"spin-up (rev < {start:.2f}) clipped", transform=ax.transAxes, fontsize=7,
                color="0.4", va="bottom")


def fig1_order_parameters(op, smooth_rev=timeline.BLOCK_REV, title=None, tl=None):
    """phi_o, phi_r, phi_a with wall layers merged (solid), the literal grid's phi_a (dotted,
    where it differs) and the random-mixing baseline of each (thin dashed, where recorded); the
    run's timeline marked when given (mark_timeline)."""
    fig, ax = plt.subplots(figsize=(10, 4))
    mark_timeline(ax, tl)
    cols = ["phi_o", "phi_r", "phi_a"]
    if smooth_rev == timeline.BLOCK_REV and all(f"{c}_smooth" in op for c in cols):  # the analysis's, at hand
        smooth = {c: op[f"{c}_smooth"] for c in cols}
    else:
        smooth = energy.running_mean(op, cols, smooth_rev)
    for col, color, label in (("phi_o", "C0", r"$\phi_o$ overall"), ("phi_r", "C1", r"$\phi_r$ radial"),
                              ("phi_a", "C2", r"$\phi_a$ axial")):
        ax.plot(op["rev"], smooth[col], color=color, label=label)
        if f"{col}_random" in op.columns:
            ax.plot(op["rev"], op[f"{col}_random"], color=color, ls="--", lw=0.6)
    if "phi_a_literal" in op.columns and (op["phi_a_literal"] != op["phi_a"]).any():
        literal = energy.running_mean(op, ["phi_a_literal"], smooth_rev)["phi_a_literal"]
        ax.plot(op["rev"], literal, color="C2", ls=":", lw=1, label=r"$\phi_a$, literal grid from the walls")
    handles = ax.get_legend_handles_labels()[0]
    if any(f"{c}_random" in op.columns for c in ("phi_o", "phi_r", "phi_a")):
        handles.append(Line2D([], [], color="k", ls="--", lw=0.6, label="random mixing (same cells)"))
    ax.set_xlabel("revolutions after onset of rotation")
    ax.set_ylabel("order parameter\n(1: random mixing, 0: fully segregated)")
    ax.set_ylim(0, 1.05)
    ax.legend(handles=handles, loc="lower left", fontsize=8)
    ax.add_artist(ax.get_legend())
    timeline_key(ax, tl)
    ax.set_title(title or f"Order parameters (running mean over {smooth_rev:g} rev)", fontsize=10)
    fig.tight_layout()
    return fig


# view name -> (horizontal axis, vertical axis, depth axis, depth sign: nearer = larger depth*sign,
# vertical axis pointing down, labels, title). Each is the view a camera there has, not its mirror
# image (screen right x screen up points at the viewer): from above, y to the right puts +x down;
# the side view is seen from -y, where the drum (turning about +y) turns clockwise.
VIEWS = {
    "top": (1, 0, 2, +1, True, "y [m]", "x [m] (down)", "top view (from +z)"),
    "bottom": (1, 0, 2, -1, False, "y [m]", "x [m]", "bottom view (from -z)"),
    "side": (0, 2, 1, -1, False, "x [m]", "z [m]", "side view (from -y; the drum turns clockwise)"),
    "front": (1, 2, 0, +1, False, "y [m]", "z [m]", "front view (from +x)"),
}


def draw_view(ax, pos, radius, species, view):
    """Discs of true radius, coloured by species, nearest drawn last (over farther ones)."""
    h, v, depth, sign, down, xl, yl, title = VIEWS[view]
    order = np.argsort(sign * pos[:, depth])
    colours = [SPECIES_COLOURS.get(int(s), "grey") for s in species[order]]
    discs = EllipseCollection(2 * radius[order], 2 * radius[order], np.zeros(len(order)), units="xy",
                              offsets=np.stack([pos[order, h], pos[order, v]], axis=1),
                              offset_transform=ax.transData, facecolors=colours, edgecolors="k", linewidths=0.2)
    ax.add_collection(discs)
    r = radius.max()
    ax.set_xlim(pos[:, h].min() - r, pos[:, h].max() + r)
    ax.set_ylim(pos[:, v].min() - r, pos[:, v].max() + r)
    if down:
        ax.invert_yaxis()
    ax.set_aspect("equal")
    ax.set_xlabel(xl)
    ax.set_ylabel(yl)
    ax.set_title(title, fontsize=9)


def species_legend(fig, species):
    handles = [plt.Line2D([], [], marker="o", ls="", color=SPECIES_COLOURS[s], label=SPECIES_NAMES[s])
               for s in sorted(set(int(s) for s in np.unique(species)))]
    fig.legend(handles=handles, loc="upper right")


def fig_bed_views(snapshot, views=("top", "side", "bottom", "front"), why=None):
    """The bed of one snapshot from four sides; why: what the snapshot is (in the title)."""
    pos = np.asarray(snapshot["pos"], dtype=float)
    radius = np.asarray(snapshot["radius"], dtype=float)
    species = np.asarray(snapshot["species"])
    fig, axes = plt.subplots(1, len(views), figsize=(4 * len(views), 4))
    for ax, view in zip(np.atleast_1d(axes), views):
        draw_view(ax, pos, radius, species, view)
    species_legend(fig, species)
    fig.suptitle(fitted_title(fig, f"Bed at revolution {float(snapshot.get('rev', np.nan)):.2f}" + (f": {why}" if why else ""),
                              fontsize=12))
    fig.tight_layout(rect=(0, 0, 0.93, 1))  # the legend beside the views
    return fig


def fig4_front_views(snapshots, why=None):
    """Front views of consecutive snapshots (the paper's fig. 4: one fast oscillation); why: how
    they were chosen (in the title)."""
    fig, axes = plt.subplots(1, len(snapshots), figsize=(4 * len(snapshots), 3.8))
    for ax, snap in zip(np.atleast_1d(axes), snapshots):
        draw_view(ax, np.asarray(snap["pos"], float), np.asarray(snap["radius"], float), np.asarray(snap["species"]),
                  "front")
        ax.set_title(f"front view (from +x), rev {float(snap['rev']):.2f}", fontsize=9)
    species_legend(fig, np.concatenate([np.asarray(s["species"]) for s in snapshots]))
    if why:
        fig.suptitle(fitted_title(fig, why), fontsize=9)
    fig.tight_layout(rect=(0, 0, 0.92, 1))  # the legend beside the views
    return fig


def fig5_dissipation(table, tl=None):
    """table: the run's dissipation table smoothed over BLOCK_REV (energy.smoothed of
    energy.dissipation_table: the analysis's dissipation_smoothed.csv). The total above, on its own
    scale after the spin-up (its relaxation by a few per cent and its rise again show); the
    collision classes below; the run's timeline marked on both, its key beside them."""
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(10, 6), sharex=True, height_ratios=(2, 3))
    mark_timeline((top, bottom), tl)
    top.plot(table["rev"], table[layout.DISS_TOTAL], "k", label="total")
    scale_to_run(top, table, [layout.DISS_TOTAL], tl)
    top.set_ylabel("total [W]")
    for col, label in energy.DISSIPATION.items():
        bottom.plot(table["rev"], table[col], label=label)
    scale_to_run(bottom, table, list(energy.DISSIPATION), tl)
    bottom.set_xlabel("revolutions after onset of rotation")
    bottom.set_ylabel("dissipation [W]")
    bottom.legend(loc="lower right", fontsize=8, ncols=2)
    timeline_key(top, tl)
    top.set_title(f"Energy dissipation, total and by collision class (running mean over {timeline.BLOCK_REV:g} rev)",
                  fontsize=10)
    fig.tight_layout()
    return fig


def fig5_wall_dissipation(table):
    """The particle-wall dissipation split into cylinder and end walls per species (runs that
    recorded it); None when the run has no split. table: as fig5_dissipation's."""
    cols = [c for c in energy.WALL_DISSIPATION if c in table]
    if not cols:
        return None
    fig, ax = plt.subplots(figsize=(8, 4))
    for col in cols:
        ax.plot(table["rev"], table[col], ls="-" if col.endswith("_cyl") else "--", label=energy.WALL_DISSIPATION[col])
    ax.plot(table["rev"], table[layout.DISS_WALLS], "k", lw=0.8, label="particle-wall total")
    ax.set_xlabel("revolutions after onset of rotation")
    ax.set_ylabel("dissipation [W]")
    ax.legend()
    ax.set_title(f"Particle-wall dissipation by wall and species (running mean over {timeline.BLOCK_REV:g} rev)")
    fig.tight_layout()
    return fig


def fig6_power(table, tl=None):
    """table: the run's power table smoothed over BLOCK_REV (energy.smoothed of energy.power_table:
    the analysis's power_smoothed.csv). The total delivered by all walls (its own scale after the
    spin-up), the cylinder's per species, the end walls' per species; the timeline marked, its key
    beside them."""
    fig, (total, cyl, ends) = plt.subplots(3, 1, figsize=(10, 7.5), sharex=True)
    mark_timeline((total, cyl, ends), tl)
    total.plot(table["rev"], table[layout.POWER_TOTAL], "k", label="total (all walls)")
    scale_to_run(total, table, [layout.POWER_TOTAL], tl)
    total.set_ylabel("total, all walls [W]")
    for ax, columns, sum_col, sum_label, ylabel in (
            (cyl, energy.POWER_CYLINDER, None, None, "cylinder [W]"),
            (ends, energy.POWER_END_WALLS, layout.POWER_END_WALLS, "end walls total", "end walls [W]")):
        for col, label in columns.items():
            ax.plot(table["rev"], table[col], label=label)
        if sum_col:
            ax.plot(table["rev"], table[sum_col], "k--", label=sum_label)
        scale_to_run(ax, table, list(columns) + ([sum_col] if sum_col else []), tl)
        ax.set_ylabel(ylabel)
    for ax in (cyl, ends):
        ax.legend(loc="lower right", fontsize=8)
    ends.set_xlabel("revolutions after onset of rotation")
    timeline_key(total, tl)
    total.set_title(f"Power delivered by the walls (running mean over {timeline.BLOCK_REV:g} rev)", fontsize=10)
    fig.tight_layout()
    return fig


def fig6_wall_contacts(walls, power):
    """Top: the fraction of each species touching the cylinder (per snapshot); bottom: the
    cylinder's power per species (power: as fig6_power's table), for the paper's mechanism (fewer
    large particles at the cylinder, less power into them)."""
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for k, sp in enumerate(layout.SPECIES):
        top.plot(walls["rev"], walls[f"fraction_on_cylinder_{sp}"], color=f"C{k}", label=sp)
        bottom.plot(power["rev"], power[layout.power_name("cyl", sp)], color=f"C{k}", label=sp)
    top.set_ylabel("fraction touching the cylinder")
    top.legend()
    bottom.set_ylabel("cylinder power [W]")
    bottom.set_xlabel("revolutions after onset of rotation")
    bottom.legend()
    top.set_title("Particles at the cylinder and the power they receive")
    fig.tight_layout()
    return fig


def fig_repose_profile(profile, L=None, info=None):
    """profile: the mean profile (report.repose_summary); info: its window (from_rev, to_rev, snapshots)."""
    info = info or {}
    window = (f", rev {info['from_rev']:.1f}-{info['to_rev']:.1f} ({info['snapshots']} snapshots)"
              if info.get("from_rev") is not None else "")
    fig, ax = plt.subplots(figsize=(6, 4))
    fitted = profile[np.isfinite(profile["angle_deg"])]
    if len(fitted):
        ax.errorbar(fitted["y"], fitted["angle_deg"], yerr=fitted["angle_se_deg"], marker="o", capsize=3)
    else:
        ax.text(0.5, 0.5, repose.NO_FIT, transform=ax.transAxes, ha="center", va="center", wrap=True)
    if L is not None:
        for y in (-L / 2, L / 2):
            ax.axvline(y, color="grey", lw=0.8)
    ax.set_xlabel("position along the axis y [m]")
    ax.set_ylabel("dynamic angle of repose [deg]")
    bars = "the line fit's standard error" if info.get("snapshots") == 1 else "standard error over the snapshots"
    ax.set_title(f"Angle of repose along the axis{window}\n(error bars: {bars})", fontsize=9)
    fig.tight_layout()
    return fig


def space_time(bed, layer):
    """(rev, slice centres as y / L, fractions (snapshots x slices)) of the rows of bed_profiles.csv
    that have the layer's slices (layer 'bed' or 'surface'; rows of an older analysis have none)."""
    cols = sorted((c for c in bed.columns if c.startswith(f"{layer}_large_")), key=lambda c: int(c.rsplit("_", 1)[1]))
    rows = bed.dropna(subset=cols[:1]) if cols else bed.iloc[:0]
    n = len(cols)
    return rows["rev"].to_numpy(), (np.arange(n) + 0.5) / max(n, 1) - 0.5, rows[cols].to_numpy(dtype=float)


def draw_space_time(ax, bed, layer, title):
    rev, y, frac = space_time(bed, layer)
    if not len(rev):
        ax.text(0.5, 0.5, "no slices in this analysis", ha="center", transform=ax.transAxes)
        return None
    edges = np.concatenate([[rev[0]], 0.5 * (rev[1:] + rev[:-1]), [rev[-1]]]) if len(rev) > 1 else np.array([rev[0] - 0.5, rev[0] + 0.5])
    image = ax.pcolormesh(edges, np.linspace(-0.5, 0.5, len(y) + 1), frac.T, cmap="Reds", vmin=0, vmax=1, shading="flat")
    ax.set_ylabel("y / L")
    ax.set_title(title, fontsize=9)
    return image


def fig_space_time(bed, L, tl=None):
    """The space-time figure of the axial-segregation literature: the fraction of large particles in
    slices along the axis (vertical) against revolution (horizontal), in the whole bed (top) and in
    its free-surface layer (bottom): bands forming, moving and merging; the timeline's common minima
    marked (mark_timeline)."""
    fig, axes = plt.subplots(2, 1, figsize=(9, 5), sharex=True, layout="constrained")
    image = None
    for ax, layer, title in zip(axes, ("bed", "surface"), ("whole bed", "free-surface layer")):
        image = draw_space_time(ax, bed, layer, f"large-particle fraction along the axis, {title}") or image
        for c in (tl or {}).get("cycles") or []:
            ax.axvline(c["rev"], color="k", lw=0.8, ls="--")
    axes[-1].set_xlabel("revolutions after onset of rotation")
    if image is not None:
        fig.colorbar(image, ax=list(axes), label="large fraction")
    return fig


# --- the report's figures over runs (analysis/reproduction.py draws them: REPORT_FIGURES) ---------
def seed_band(tables, column, step_rev=0.125):
    """Mean and standard deviation over runs of `column` on a common revolution grid (each run
    interpolated, only where every run has data): DataFrame(rev, mean, std, runs)."""
    tables = [t for t in tables if len(t) and t[column].notna().any()]
    if not tables:
        return pd.DataFrame(columns=["rev", "mean", "std", "runs"])
    top = min(float(t["rev"].max()) for t in tables)
    grid = np.arange(0.0, top + 1e-9, step_rev)
    values = np.array([np.interp(grid, t["rev"].to_numpy(), t[column].to_numpy()) for t in tables])
    std = values.std(axis=0, ddof=1) if len(tables) > 1 else np.zeros(len(grid))
    return pd.DataFrame({"rev": grid, "mean": values.mean(axis=0), "std": std, "runs": len(tables)})


def draw_seed_band(ax, tables, column, color, label):
    """On ax: each run's quarter-revolution mean of `column` thin, the mean over runs thick with
    +- one standard deviation shaded."""
    smooth = [pd.DataFrame({"rev": t["rev"], column: energy.running_mean(t, [column])[column]})
              for t in tables if len(t) and column in t]
    for sm in smooth:
        ax.plot(sm["rev"], sm[column], color=color, lw=0.5, alpha=0.5)
    band = seed_band(smooth, column)
    if len(band):
        ax.plot(band["rev"], band["mean"], color=color, lw=2, label=f"{label} (mean of {int(band['runs'].iloc[0])})")
        ax.fill_between(band["rev"], band["mean"] - band["std"], band["mean"] + band["std"], color=color, alpha=0.2)


def fig1_seed_band(ops, title):
    """Fig. 1 over seeds: each run thin, the mean thick, +- one standard deviation shaded."""
    fig, ax = plt.subplots(figsize=(8, 4))
    for column, color, label in (("phi_o", "C0", r"$\phi_o$"), ("phi_r", "C1", r"$\phi_r$"), ("phi_a", "C2", r"$\phi_a$")):
        draw_seed_band(ax, ops, column, color, label)
    ax.set_xlabel("revolutions after onset of rotation")
    ax.set_ylabel("order parameter\n(1: random mixing; quarter-rev mean)")
    ax.set_ylim(0, 1.05)
    ax.set_title(title + "\n(each run thin, their mean thick, ± one standard deviation shaded)", fontsize=10)
    ax.legend(loc="lower left")
    fig.tight_layout()
    return fig


def fig_repose_side_by_side(profiles):
    """Angle of repose along the axis for several studies (y / L so drums of any length compare)."""
    fig, ax = plt.subplots(figsize=(7, 4))
    for label, (profile, L) in profiles.items():
        ax.errorbar(profile["y"] / L, profile["angle_deg"], yerr=profile["angle_se_deg"], marker="o", capsize=3,
                    label=label)
    ax.set_xlabel("y / L")
    ax.set_ylabel("angle of repose [deg]")
    ax.legend()
    fig.tight_layout()
    return fig


def fig_energy_seed_means(tss, columns, title, ylabel):
    """A fig. 5 / fig. 6 panel over seeds: for each column its quarter-revolution mean per run
    (thin) and the mean over runs with +- one standard deviation (thick, shaded)."""
    fig, ax = plt.subplots(figsize=(8, 4))
    for k, (column, label) in enumerate(columns.items()):
        draw_seed_band(ax, tss, column, f"C{k}", label)
    scale_lines_after(ax, 1.0)
    ax.set_xlabel("revolutions after onset of rotation")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig




def fig_timeline(run):
    """Fig. 1 and the total dissipation of one run, with its timeline marked: the spin-up's end,
    phi_r's first minimum, each common minimum and its rise, the relaxation, the final state."""
    op, d, tl = run.order_parameters, run.dissipation, run.timeline
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(11, 6), sharex=True)
    if len(op):
        smooth = energy.running_mean(op, ["phi_o", "phi_r", "phi_a"])
        for col, color in (("phi_o", "C0"), ("phi_r", "C1"), ("phi_a", "C2")):
            top.plot(op["rev"], smooth[col], color=color, label=col)
    if len(d):
        sm = energy.smoothed(d[["rev", layout.DISS_TOTAL]])
        bottom.plot(sm["rev"], sm[layout.DISS_TOTAL], "k", lw=0.8, label="total dissipation")
    mark_timeline((top, bottom), tl)
    if len(d):
        scale_to_run(bottom, sm, [layout.DISS_TOTAL], tl)
    top.set_ylabel("order parameter (quarter-rev mean)")
    top.legend(loc="lower left", fontsize=8)
    top.add_artist(top.get_legend())
    bottom.set_ylabel("dissipation [W]")
    bottom.set_xlabel("revolutions after onset of rotation")
    timeline_key(top, tl)
    top.set_title(f"{run.name}: the run's own timeline", fontsize=10)
    fig.tight_layout()
    return fig


def fig_space_time_side_by_side(shown):
    """The space-time figure of each drum side by side (shown: [(label, runs.RunTables)]): the
    large-particle fraction along the axis against revolution, whole bed above, free-surface layer
    below; the common minima of the run's timeline dashed."""
    fig, axes = plt.subplots(2, len(shown), figsize=(4.5 * len(shown), 5), squeeze=False, layout="constrained")
    image = None
    for j, (label, run) in enumerate(shown):
        for i, layer in enumerate(("bed", "surface")):
            ax = axes[i, j]
            image = draw_space_time(ax, run.bed_profiles, layer, f"{label}: {'whole bed' if layer == 'bed' else 'surface layer'}") or image
            for c in run.timeline.get("cycles") or []:
                ax.axvline(c["rev"], color="k", lw=0.8, ls="--")
            if i == 1:
                ax.set_xlabel("revolutions")
    if image is not None:
        fig.colorbar(image, ax=list(axes.ravel()), label="large fraction", shrink=0.8)
    return fig
