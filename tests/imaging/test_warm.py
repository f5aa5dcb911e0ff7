"""The warm-up compiles what the pipeline runs (imaging.warm_up)."""

import json
import subprocess
import sys

from imaging import synthetic, synthetic_rig

# Run in a fresh interpreter: in this one other tests have run the kernels.
# Every numba kernel of the packages a photo's processing imports, with the
# number of compiled signatures it holds after the warm-up and after a rig
# run's frame fit and photos; a kernel first compiled (or loaded) after the
# warm-up is one a Ctrl-C can interrupt while numba writes its cache.
_SCRIPT = """
import json, sys
import numba
import imaging
from imaging import ProcessConfig, PhotoSetup, fit_run_frame, process_photo
from dataclasses import replace

def kernels():
    return {f"{name}.{attr}": len(value.signatures)
            for name, module in list(sys.modules.items())
            if name.split(".")[0] in ("imaging", "acquisition")
            for attr, value in vars(module).items()
            if isinstance(value, numba.core.registry.CPUDispatcher)}

imaging.warm_up()
warm = kernels()
paths = sys.argv[1:]
config = ProcessConfig(cell_width_mm=8.0, margin_mm=2.0)
frame, problems = fit_run_frame(paths, config)
config = replace(config, setup=PhotoSetup(run_frame=frame))
for path in paths:
    process_photo(path, config)
print(json.dumps({"warm": warm, "after": kernels(), "frame": frame is not None}))
"""


def test_warm_up_compiles_every_kernel_a_rig_run_runs(tmp_path):
    # Three taps of one fixed camera: the rig's view, the tap's packing and noise.
    paths = []
    for k in range(3):
        x, y, z = synthetic.dense_packing(120, 8.0, seed=40 + k)
        image, truth = synthetic_rig.render_rig(x, y, 1.0, z, cell_width_mm=8.0, px_per_mm=14.0,
                                                style="back", seed=5, noise_seed=k, margin_mm=2.0,
                                                view_top_mm=20.0)
        paths.append(tmp_path / f"tap_{k:04d}.png")
        synthetic.write_photo(paths[-1], image, truth)
    done = subprocess.run([sys.executable, "-c", _SCRIPT, *map(str, paths)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    seen = json.loads(done.stdout)
    assert seen["frame"], "the three photos share no frame: the run path was not run"
    late = {name: n for name, n in seen["after"].items() if n > seen["warm"].get(name, 0)}
    assert late == {}, f"kernels first run after the warm-up: {late}"
