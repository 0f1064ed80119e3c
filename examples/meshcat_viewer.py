"""Show the robot in Meshcat, play a run, save it as one HTML file.

    python examples/meshcat_viewer.py          # writes examples/output/paper_impact.html
    python examples/meshcat_viewer.py --live   # also serves it on loopback

Needs the viz extra: pip install 'mobman_pin[viz]'.
"""

import sys
import time
from pathlib import Path

from mobman_pin.scenario.experiment import run
from mobman_pin.scenario.files import load_scenario, shipped_scenario
from mobman_pin.viewer import LiveViewer, Scene, save_html

scenario = load_scenario(shipped_scenario("paper_impact"), ["duration=14"])
robot = scenario.robot.load()
result = run(scenario, robot)

OUTPUT = Path(__file__).resolve().parent / "output"  # git-ignored
path = save_html(robot, result, OUTPUT / "paper_impact.html", fps=30)
print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB): open it in any browser, no server needed")

if "--live" in sys.argv:
    with LiveViewer() as live:
        live.send_scene(Scene(robot, result))
        print(f"open {live.web_url}; Ctrl-C to stop")
        try:
            while True:
                time.sleep(1)
        except KeyboardInterrupt:
            pass
