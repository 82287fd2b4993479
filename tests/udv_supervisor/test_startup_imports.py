"""What a process loads before it does anything: every ``udv`` command builds the whole
parser first, and every node process imports its module. Libraries that only some work needs
(scipy for the model's steady-state solve and ZOH discretisation, rosbags and mcap for bags,
scikit-learn for training the levels, matplotlib for plots) load where that work is done.

On this project's 2-core machine (session 12), scipy alone was 0.5 s of the sim bridge's
start-up and 0.3 s of the steering controller's, with five node processes starting at once:
a one-second lockstep mission took 6.7 s from launch to the graph's match, 4.0 s without it.
"""

import subprocess
import sys

import pytest

HEAVY = ("scipy", "rosbags", "sklearn", "matplotlib", "mcap")


def _loaded(code: str) -> list[str]:
    probe = code + f"\nimport sys\nprint(' '.join(m for m in {HEAVY!r} if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    return out.stdout.split()


def test_building_the_parser_imports_no_heavy_library():
    """``udv sim walking`` once paid half a second for scipy, through the bag tools' steering
    state labels, that only the bag commands need."""
    assert _loaded("import sys\nfrom udv_supervisor.cli import build_parser\nbuild_parser()\n"
                   "assert 'rclpy' not in sys.modules, 'the parser loaded rclpy'") == []


@pytest.mark.parametrize("module", ["udv_supervisor.node", "udv_steering_ctrl.node", "udv_walking_ctrl.node",
                                    "udv_sim_bridge.node", "udv_sim_bridge.driver_node", "udv_supervisor.compose"])
def test_a_node_module_imports_no_heavy_library(module):
    assert _loaded(f"import sys\nimport {module}") == []
