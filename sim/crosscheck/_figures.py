"""One matplotlib figure per scene (Agg backend; no display needed)."""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)
import numpy as np  # noqa: E402

__all__ = ["draw"]


def _disks(ax, pos, title, width):
    # Rows (x, y) of unit disks or (x, y, d) [d].
    for row in pos:
        ax.add_patch(plt.Circle((row[0], row[1]), 0.5 * (row[2] if len(row) > 2 else 1.0),
                                fill=False))
    ax.axvline(0.0, color="k")
    ax.axvline(width, color="k")
    ax.axhline(0.0, color="k")
    ax.set_xlim(-0.5, width + 0.5)
    ax.set_ylim(-0.5, max(float(np.max(pos[:, 1])) + 1.0, width))
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=8)


def draw(result, path):
    """Draw ``result`` (a `SceneResult`) into ``path`` (PNG)."""
    tr = result.traces
    if result.name.startswith("1"):
        fig, ax = plt.subplots(figsize=(7, 4))
        for label in tr:
            if label not in ("theory", "continuum"):
                t, y = tr[label]
                ax.plot(t, y - 0.5, label=label, lw=1)
        for h in tr["theory"]:
            ax.axhline(h, ls=":", color="k", lw=0.8)
        for h in tr["continuum"]:
            ax.axhline(h, ls="--", color="0.5", lw=0.8)
        ax.set_yscale("symlog", linthresh=1e-3)
        ax.set_xlabel("t [sqrt(d/g)]")
        ax.set_ylabel("height above contact [d]\ndotted: e^{2k} h0; dashed: soft, g in contact")
        ax.legend(fontsize=8)
    elif result.name.startswith("2"):
        fig, ax = plt.subplots(figsize=(6, 4))
        curve = np.array(tr["curve"])
        th = np.radians(np.linspace(0.0, 90.0, 181))
        mu = tr["mu"]
        theory = np.where(np.tan(th) <= 3 * mu, 2 / 3 * np.sin(th), np.sin(th) - mu * np.cos(th))
        ax.plot(np.degrees(th), theory, "k-", label="theory")
        ax.plot(curve[:, 0], curve[:, 1], "o", mfc="none", label="tapbed")
        ax.plot(curve[:, 0], curve[:, 2], "x", label="pymunk")
        ax.axvline(np.degrees(np.arctan(3 * mu)), ls=":", color="k")
        ax.set_xlabel("incline [deg]")
        ax.set_ylabel("acceleration [g]")
        ax.legend(fontsize=8)
    elif result.name.startswith("4"):
        fig, ax = plt.subplots(figsize=(6, 4))
        xs, ys = tr["tapbed"]
        ax.plot(xs[:, 0], ys[:, 0], "b-", label="tapbed A")
        ax.plot(xs[:, 1], ys[:, 1], "r-", label="tapbed B")
        rows = tr["pymunk"]
        ax.plot(rows[:, 1], rows[:, 2], "b:", label="pymunk A")
        ax.plot(rows[:, 3], rows[:, 4], "r:", label="pymunk B")
        ax.set_xlabel("x [d]")
        ax.set_ylabel("y [d]")
        ax.legend(fontsize=8)
    elif result.name == "3 silo":
        configs = [k for k in tr if k.startswith("mu=") and not k.startswith("mu=0,")]
        fig, axes = plt.subplots(1, 1 + len(configs), figsize=(4 + 2 * len(configs), 6),
                                 gridspec_kw={"width_ratios": [2] + [1] * len(configs)})
        ax = axes[0]
        for label, prof in tr["profiles"].items():
            line, = ax.plot(prof["depth"], prof["push"], ".", ms=4, label=f"{label} measured")
            ax.plot(prof["depth"], prof["fit"], "-", color=line.get_color(),
                    label=f"{label} Janssen fit")
        ax.set_xlabel("depth below the surface [d]")
        ax.set_ylabel("wall push above that depth, both walls [m g]")
        ax.legend(fontsize=7)
        for ax, label in zip(axes[1:], configs):
            _disks(ax, tr[label], label, tr["width"])
    else:
        width = tr["width"]
        panels = {k: v for k, v in tr.items() if k != "width"}
        fig, axes = plt.subplots(1, len(panels), figsize=(3 * len(panels), 4), squeeze=False)
        for ax, (label, pos) in zip(axes[0], panels.items()):
            pos = np.column_stack(pos) if isinstance(pos, tuple) else pos
            _disks(ax, pos, label, width)
    fig.suptitle(result.name)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
