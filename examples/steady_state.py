# %% [markdown]
# # From a run folder to a steady state
#
# One run folder of tap photos (DESIGN section 4) -> the phi table -> the
# steady-state packing fraction with its correlated error -> a figure.
# Runs as a plain script (`python examples/steady_state.py`) or cell by cell
# in Jupyter / VS Code (`# %%` cells). `TAPBED_RUN` and `TAPBED_OUT` pick
# another run folder and output folder.

# %%
import os
import sys
from pathlib import Path

import matplotlib

if "ipykernel" not in sys.modules:
    matplotlib.use("Agg")  # a script writes the figure to a file, with no window
import matplotlib.pyplot as plt

import compare
import imaging

ROOT = Path(__file__).resolve().parents[1] if "__file__" in globals() else Path.cwd()
RUN = Path(os.environ.get("TAPBED_RUN", ROOT / "sample_data" / "experiment" / "nu25hz_g04.0"))
OUT = Path(os.environ.get("TAPBED_OUT", "tapbed-example"))

# %% The photos -> the phi table (a DataFrame; a second call skips the photos done)
table = imaging.process_run(RUN, OUT, workers=1)
ok = table[table["status"] == "ok"]
print(table[["tap", "image", "gamma", "phi", "n_beads", "status"]].to_string(index=False))

# %% The steady state: MSER transient, correlated error, drift test
state = compare.steady_state(ok["phi"])
print(f"phi = {state.mean:.4f} +- {state.sem:.4f} over {state.n} steady taps "
      f"(transient {state.transient} taps, tau_int {state.tau_int:.2f}, drift {state.drift:.2f})")

# %% The figure: phi against tap, the steady mean and its error band
fig, ax = plt.subplots(figsize=(6, 3.5))
ax.plot(ok["tap"], ok["phi"], "o-", ms=3, label="phi per tap")
steady_taps = ok["tap"].iloc[state.transient:]
if state.n:
    ax.axvspan(steady_taps.iloc[0], steady_taps.iloc[-1], color="0.92", label="steady part")
    ax.axhline(state.mean, color="C1", label=f"mean {state.mean:.4f}")
    if state.n > 1:
        ax.axhspan(state.mean - state.sem, state.mean + state.sem, color="C1", alpha=0.25)
ax.set_xlabel("tap")
ax.set_ylabel("packing fraction phi")
ax.set_title(f"{RUN.name}: Gamma {ok['gamma'].mean():.2f}")
ax.legend(fontsize=8)
fig.tight_layout()
figure = OUT / "steady_state.png"
fig.savefig(figure, dpi=120)
print(f"figure: {figure}")
