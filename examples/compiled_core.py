"""The same run on both loops: the compiled core and the Python reference.

    python examples/compiled_core.py

Runs 10 s of the paper's impact scenario with the observer on each backend,
prints the wall times and the largest difference between the two
trajectories. Without a built core (no C++ compiler when the package was
installed, or MOBMAN_PIN_CORE=off) it says so and runs the Python loop only.
"""

import time

import numpy as np

from mobman_pin.compiled import bridge as core
from mobman_pin.scenario.experiment import run
from mobman_pin.scenario.files import load_scenario, shipped_scenario

scenario = load_scenario(shipped_scenario("paper_impact"), ["duration=10"])
print(f"loop: {core.status()}")
backends = ["python", "compiled"] if core.available() else ["python"]
results = {}
for backend in backends:
    start = time.perf_counter()
    results[backend] = run(scenario, backend=backend)
    wall = time.perf_counter() - start
    print(
        f"{backend:>8}: {len(results[backend])} samples in {wall:.2f} s "
        f"(build included), RMS error {1e3 * results[backend].metadata['metrics']['rms_norm']:.3f} mm"
    )
if len(results) == 2:
    python, compiled = results["python"], results["compiled"]
    for name in ("q", "eta", "tau", "d_hat"):
        a, b = getattr(python, name), getattr(compiled, name)
        print(f"  {name:>5}: max |python - compiled| / max |python| = {np.max(np.abs(a - b)) / np.max(np.abs(a)):.1e}")
