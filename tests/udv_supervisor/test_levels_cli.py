"""udv levels train: the data set of section 4.2-1 and a loadable, ordered levels file."""

import numpy as np

from udv_sim_bridge.walk_data import training_data
from udv_supervisor import cli
from udv_walking_ctrl.levels import load_levels


def test_training_data_shape_determinism_and_physics():
    e, ec = training_data(n_steps=40, samples_per_step=10, seed=3)
    assert e.shape == ec.shape == (400, 2)
    assert np.all(np.isfinite(e)) and np.all(np.isfinite(ec))
    e2, _ = training_data(n_steps=40, samples_per_step=10, seed=3)
    assert np.array_equal(e, e2)
    assert np.abs(e).max() < 0.3  # ZMP deviations of centimetres, not a falling robot


def test_cli_writes_ordered_levels(tmp_path, capsys):
    out = tmp_path / "levels.json"
    assert cli.main(["levels", "train", "--samples", "3000", "--seed", "2", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "Table 1" in text and "L5" in text
    lv = load_levels(out)
    for axis in ("x", "y"):
        c = np.asarray(lv.centres(axis))
        norm = np.sqrt(0.7 * c[:, 0] ** 2 + 0.3 * c[:, 1] ** 2)
        assert np.all(np.diff(norm) > 0)  # L1 very stable ... L5 destabilised
    assert cli.main(["levels", "train", "--samples", "10", "--out", str(out)]) == 2
