# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#   kernelspec:
#     name: python3
# ---

# %% [markdown]
# # A tour of trajopt from Python
#
# Load a shipped problem, solve and validate it in closed loop, plot from the `Result`, and
# sweep one field. Open it as a notebook with `jupytext --to notebook tour.py`, or run it as a
# script: `python docs/examples/tour.py` (it writes into `./tour-output/`).

# %%
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import trajopt  # noqa: E402

out = Path("tour-output")
out.mkdir(exist_ok=True)

# %% [markdown]
# ## Load and run
# `trajopt.load` takes a path or the name of a shipped file, with `field=value` overrides.

# %%
problem = trajopt.load("rankine_circle_center", overrides=["flow.v_max=0.5"])
result = trajopt.run(problem)
print(result.status.value, result.x, round(result.objective, 3))
print("design verdict:", "passed" if result.validation.verdict.passed else "failed")
for reason in result.validation.verdict.reasons():
    print("  ", reason)

# %% [markdown]
# ## Plot from the result
# `result.map` is an `xarray.Dataset` of every metric over the decision grid; the closed-loop
# validation's trajectory is in `result.validation.traces`.

# %%
xi = result.map["unobservability_index"].squeeze()
fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
left.semilogy(xi["center_distance"], xi, ".-", label="ξ over centre distance")
left.axvline(result.x["center_distance"], color="C3", ls=":", label="chosen")
left.set_xlabel("circle-centre distance |c0| (length units)")
left.set_ylabel("unobservability index ξ (dimensionless)")
left.legend()
path = result.validation.traces.positions[:, 0, 0]
right.plot(path.real, path.imag, lw=1, label="vehicle path")
right.plot(0, 0, "k+", label="vortex centre")
right.set_aspect("equal")
right.set_xlabel("x (length units)")
right.set_ylabel("y (length units)")
right.legend()
fig.tight_layout()
fig.savefig(out / "tour.png")

# %% [markdown]
# ## Sweep a field
# Every variant is solved and validated; the dataset has one row per variant.

# %%
ds = trajopt.sweep("rankine_circle_center", grid={"flow.v_max": [0.4, 0.5, 0.6]}, out=out / "v_max.nc", force=True)
table = ds[["objective", "x_center_distance", "status"]].to_dataframe()
print(table)
assert np.all(ds["status"].values == "optimal")
