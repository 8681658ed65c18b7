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
mark_timeline           the run's timeline (analysis/timeline.py) marked on any of the axes above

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
from matplotlib.collections import EllipseCollection  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from PIL import Image  # noqa: E402  (matplotlib's own dependency)

from analysis import energy, repose  # noqa: E402
from yade_scripts import layout  # noqa: E402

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


TIMELINE_KEY = ("dotted: end of the spin-up (grey), phi_r's first minimum (orange); solid: a common minimum of "
                "phi_o and phi_a (+- shaded), hatched: its rise; dash-dot black: the quasi-plateau ends (phi_o and "
                "phi_a fall into the next minimum); dashed purple: the dissipation leaves its early level, dash-dot purple: it "
                "rises again; grey band: the final state")


def timeline_title(ax, title, tl):
    """A title, with the key of mark_timeline's marks under it when a timeline is marked."""
    key = "\n".join(textwrap.wrap(TIMELINE_KEY, 110))
    ax.set_title(title + (f"\n{key}" if tl else ""), fontsize=10 if not tl else 7)


def mark_timeline(axes, tl):
    """On each of axes (against revolutions): the end of the spin-up (grey), phi_r's first minimum
    (orange), each common minimum of phi_o and phi_a (solid black, +- its uncertainty shaded), the
    rise after it (hatched to its end) and the end of its quasi-plateau (dash-dot black), the start
    of the dissipation's relaxation (dashed purple) and its rise again (dash-dot purple), the final
    state (grey band). tl: a timeline dict, or None (nothing marked)."""
    if not tl:
        return
    for ax in np.atleast_1d(axes):
        if tl.get("spin_up"):
            ax.axvline(tl["spin_up"]["rev"], color="0.5", lw=0.8, ls=":")
        if tl.get("radial"):
            ax.axvline(tl["radial"]["rev"], color="C1", lw=0.8, ls=":")
        for k, c in enumerate(tl.get("cycles") or []):
            ax.axvline(c["rev"], color="k", lw=1.0)
            ax.axvspan(c["rev"] - c["uncertainty"], c["rev"] + c["uncertainty"], color="k", alpha=0.08, lw=0)
            ax.axvspan(c["rise"]["from_rev"], c["rise"]["to_rev"], fill=False, hatch="//", ec="0.7", lw=0)
            if (c["rise"].get("plateau") or {}).get("ended"):
                ax.axvline(c["rise"]["plateau"]["to_rev"], color="k", lw=0.8, ls="-.")
        rel = tl.get("relaxation") or {}
        if rel.get("rev") is not None:
            ax.axvline(rel["rev"], color="C4", lw=0.8, ls="--")
            if (rel.get("rise") or {}).get("reached"):
                ax.axvline(rel["rise"]["rev"], color="C4", lw=0.8, ls="-.")
        fin = tl.get("final") or {}
        if fin.get("reached"):
            ax.axvspan(fin["from_rev"], fin["to_rev"], color="0.5", alpha=0.15, lw=0)


def fig1_order_parameters(op, smooth_rev=0.25, title=None, tl=None):
    """phi_o, phi_r, phi_a with wall layers merged (solid), the literal grid's phi_a (dotted,
    where it differs) and the random-mixing baseline of each (thin dashed, where recorded); the
    run's timeline marked when given (mark_timeline)."""
    fig, ax = plt.subplots(figsize=(8, 4))
    mark_timeline(ax, tl)
    smooth = energy.running_mean(op, ["phi_o", "phi_r", "phi_a"], smooth_rev)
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
    timeline_title(ax, title or f"Order parameters (running mean over {smooth_rev:g} rev)", tl)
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


def fig5_dissipation(diss, smooth_rev=0.25, tl=None):
    """diss: energy.dissipation_table of the run."""
    table = energy.smoothed(diss, smooth_rev)
    fig, ax = plt.subplots(figsize=(8, 4))
    mark_timeline(ax, tl)
    for col, label in energy.DISSIPATION.items():
        ax.plot(table["rev"], table[col], label=label)
    ax.plot(table["rev"], table["diss_total"], "k", label="total")
    ax.set_xlabel("revolutions after onset of rotation")
    ax.set_ylabel("dissipation [W]")
    ax.legend()
    timeline_title(ax, f"Energy dissipation by collision class (running mean over {smooth_rev:g} rev)", tl)
    fig.tight_layout()
    return fig


def fig5_wall_dissipation(diss, smooth_rev=0.25):
    """The particle-wall dissipation split into cylinder and end walls per species (runs that
    recorded it); None when the run has no split."""
    table = energy.smoothed(diss, smooth_rev)
    cols = [c for c in energy.WALL_DISSIPATION if c in table]
    if not cols:
        return None
    fig, ax = plt.subplots(figsize=(8, 4))
    for col in cols:
        ax.plot(table["rev"], table[col], ls="-" if col.endswith("_cyl") else "--", label=energy.WALL_DISSIPATION[col])
    ax.plot(table["rev"], table["diss_walls"], "k", lw=0.8, label="particle-wall total")
    ax.set_xlabel("revolutions after onset of rotation")
    ax.set_ylabel("dissipation [W]")
    ax.legend()
    ax.set_title(f"Particle-wall dissipation by wall and species (running mean over {smooth_rev:g} rev)")
    fig.tight_layout()
    return fig


def fig6_power(power, smooth_rev=0.25, tl=None):
    """power: energy.power_table of the run."""
    table = energy.smoothed(power, smooth_rev)
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    mark_timeline((top, bottom), tl)
    for col, label in energy.POWER_CYLINDER.items():
        top.plot(table["rev"], table[col], label=label)
    top.plot(table["rev"], table["power_total"], "k", label="total (all walls)")
    top.set_ylabel("power [W]: cylinder per species,\nand all walls together")
    top.legend()
    for col, label in energy.POWER_END_WALLS.items():
        bottom.plot(table["rev"], table[col], label=label)
    bottom.plot(table["rev"], table["power_end_walls"], "k--", label="end walls total")
    bottom.set_ylabel("end-wall power [W]")
    bottom.set_xlabel("revolutions after onset of rotation")
    bottom.legend()
    timeline_title(top, f"Power delivered by the walls (running mean over {smooth_rev:g} rev)", tl)
    fig.tight_layout()
    return fig


def fig6_wall_contacts(walls, power, smooth_rev=0.25):
    """Top: the fraction of each species touching the cylinder (per snapshot); bottom: the
    cylinder's power per species, for the paper's mechanism (fewer large particles at the
    cylinder, less power into them)."""
    power = energy.smoothed(power, smooth_rev)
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

