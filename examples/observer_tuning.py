"""The observer's bandwidth under a physical robot's sensors: error against noise.

Runs the tuning study of mobman_pin.studies.observer_tuning on the shipped physical_impact
scenario (encoders, odometry, delay, torque limits, lag, friction): for each
bandwidth from 5 to 500 1/s and each observer order, the max tracking error
after the transient and the torque noise; writes tuning.png, tuning.md and
tuning.json and prints the table. `mobman reproduce` runs the same study.
About 90 s on two cores.

    python examples/observer_tuning.py [--out examples/output] [--bandwidths 5 10 20 50 100 200 500]
"""

import argparse
from pathlib import Path

from mobman_pin.scenario.files import load_scenario, shipped_scenario
from mobman_pin.studies.observer_tuning import BANDWIDTHS, observer_tuning, tuning_table, write_study

parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
parser.add_argument("--out", default=str(Path(__file__).resolve().parent / "output"), help="output folder")
parser.add_argument("--bandwidths", type=float, nargs="+", default=list(BANDWIDTHS), help="l values [1/s]")
parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="scenario override")
args = parser.parse_args()

study = observer_tuning(load_scenario(shipped_scenario("physical_impact"), args.set), args.bandwidths)
paths = write_study(study, args.out)
print(tuning_table(study))
best = study["best"]
for order in (1, 2):
    if best[order]:
        print(
            f"order {order}: best l = {best[order]['bandwidth']:g} 1/s, "
            f"max error {1e3 * best[order]['max_error']:.2f} mm"
        )
print(f"the paper's L at this rate: {study['paper_gains']} 1/s")
print("written: " + ", ".join(str(p) for p in paths.values()))
