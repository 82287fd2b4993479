"""K-means stability grading of section 4.2-1: training, Eq. 18, Table 1, levels files."""

import json
import math

import numpy as np
import pytest

from udv_model import paper
from udv_walking_ctrl.levels import (
    SCHEMA,
    SCHEMA_VERSION,
    TABLE1_PRESET,
    Levels,
    load_levels,
    save_levels,
    train_levels,
    weighted_features,
)

W = paper.KMEANS_WEIGHTS


def eq18_assign(e, ec, centres, weights=W):
    """Eq. 18 computed directly: argmin_j sqrt(0.7 (e-e_j)^2 + 0.3 (ec-ec_j)^2)."""
    e = np.abs(np.asarray(e))[:, None]
    ec = np.abs(np.asarray(ec))[:, None]
    c = np.asarray(centres)
    rho = np.sqrt(weights[0] * (e - c[None, :, 0]) ** 2 + weights[1] * (ec - c[None, :, 1]) ** 2)
    return np.argmin(rho, axis=1) + 1


def synthetic(n_per=400, seed=1):
    """Five well-separated clusters per axis, signs random (the grading uses magnitudes)."""
    rng = np.random.default_rng(seed)
    truth_x = np.array([[0.01, 0.01], [0.03, 0.03], [0.06, 0.04], [0.09, 0.06], [0.12, 0.08]])
    truth_y = truth_x * 0.5
    e = np.empty((5 * n_per, 2))
    ec = np.empty((5 * n_per, 2))
    for i, truth in enumerate((truth_x, truth_y)):
        pts = np.concatenate([c + rng.normal(0.0, 0.001 * (i + 1) / 2, (n_per, 2)) for c in truth])
        pts = np.abs(pts) * rng.choice([-1.0, 1.0], size=pts.shape)
        perm = rng.permutation(len(pts))
        e[:, i] = pts[perm, 0]
        ec[:, i] = pts[perm, 1]
    return e, ec, truth_x, truth_y


def test_kmeans_recovers_five_separated_clusters_in_order():
    e, ec, tx, ty = synthetic()
    lv = train_levels(e, ec, seed=0)
    assert lv.n_levels == paper.KMEANS_LEVELS
    np.testing.assert_allclose(lv.centres("x"), tx, atol=3e-4)
    np.testing.assert_allclose(lv.centres("y"), ty, atol=3e-4)
    assert lv.weights == W
    # Each sample lands on its own cluster's level.
    for axis, truth in (("x", tx), ("y", ty)):
        i = 0 if axis == "x" else 1
        true_level = eq18_assign(e[:, i], ec[:, i], truth)
        np.testing.assert_array_equal(lv.level_array(axis, e[:, i], ec[:, i]), true_level)


def test_single_paper_style_run_also_orders_levels():
    e, ec, _, _ = synthetic(n_per=100, seed=5)
    lv = train_levels(e, ec, seed=3, n_init=1)
    for axis in ("x", "y"):
        c = lv.centres(axis)
        norms = W[0] * c[:, 0] ** 2 + W[1] * c[:, 1] ** 2
        assert np.all(np.diff(norms) > 0)


def test_sqrt_weight_scaling_is_eq18():
    rng = np.random.default_rng(7)
    e = rng.uniform(-0.2, 0.2, 5000)
    ec = rng.uniform(-0.1, 0.1, 5000)
    # Euclidean distance between scaled features == Eq. 18 distance.
    f = weighted_features(e, ec, W)
    cen = np.array(TABLE1_PRESET.x)
    fc = weighted_features(cen[:, 0], cen[:, 1], W)
    d_scaled = np.linalg.norm(f[:, None, :] - fc[None, :, :], axis=2)
    d_eq18 = np.sqrt(W[0] * (np.abs(e)[:, None] - cen[None, :, 0]) ** 2
                     + W[1] * (np.abs(ec)[:, None] - cen[None, :, 1]) ** 2)
    np.testing.assert_allclose(d_scaled, d_eq18, rtol=1e-12)
    # And the scalar and vector level() agree with Eq. 18's argmin.
    direct = eq18_assign(e, ec, cen)
    np.testing.assert_array_equal(TABLE1_PRESET.level_array("x", e, ec), direct)
    assert [TABLE1_PRESET.level("x", a, b) for a, b in zip(e[:500], ec[:500])] == direct[:500].tolist()
    # The weights matter: unweighted distance assigns some of these differently.
    assert (eq18_assign(e, ec, cen, weights=(0.5, 0.5)) != direct).any()


def test_trained_centres_are_a_fixed_point_of_the_weighted_lloyd_iteration():
    """Eq. 18 assignment, then cluster means (steps (2)-(3)) reproduce the
    trained centres: the clustering is K-means under the paper's metric, not
    under the plain Euclidean one (the data are spread so the metric matters)."""
    rng = np.random.default_rng(11)
    n = 3000
    e = rng.uniform(0.0, 0.12, (n, 2))
    ec = rng.uniform(0.0, 0.12, (n, 2))
    lv = train_levels(e, ec, seed=2)
    for i, axis in enumerate(("x", "y")):
        c = lv.centres(axis)
        lab = eq18_assign(e[:, i], ec[:, i], c)
        means = np.array([[e[lab == j, i].mean(), ec[lab == j, i].mean()] for j in range(1, 6)])
        np.testing.assert_allclose(means, c, atol=1e-9)
    # Plain (unweighted) K-means gives different centres on these data.
    lv_plain = train_levels(e, ec, seed=2, weights=(0.5, 0.5))
    assert np.abs(lv_plain.centres("x") - lv.centres("x")).max() > 2e-3


def test_table1_preset_is_table1_and_each_centre_is_its_own_level():
    assert TABLE1_PRESET.x == tuple((r[0], r[1]) for r in paper.TABLE1)
    assert TABLE1_PRESET.y == tuple((r[2], r[3]) for r in paper.TABLE1)
    for axis, cs in (("x", TABLE1_PRESET.x), ("y", TABLE1_PRESET.y)):
        assert [TABLE1_PRESET.level(axis, e, ec) for e, ec in cs] == [1, 2, 3, 4, 5]
        # Signs do not matter (the centres are magnitudes).
        assert [TABLE1_PRESET.level(axis, -e, -ec) for e, ec in cs] == [1, 2, 3, 4, 5]
    assert TABLE1_PRESET.level("x", 0.0, 0.0) == 1
    assert TABLE1_PRESET.level("x", 1.0, 1.0) == 5
    # X and Y use their own columns: |e| = 0.06 is L3 on X but L5 on Y.
    assert TABLE1_PRESET.level("x", 0.06, 0.04) == 3
    assert TABLE1_PRESET.level("y", 0.06, 0.05) == 5


def test_level_rejects_non_finite_and_bad_axis():
    with pytest.raises(ValueError):
        TABLE1_PRESET.level("x", math.nan, 0.0)
    with pytest.raises(ValueError):
        TABLE1_PRESET.level("y", 0.0, math.inf)
    with pytest.raises(ValueError, match="axis"):
        TABLE1_PRESET.level("z", 0.0, 0.0)


def test_levels_file_round_trip(tmp_path):
    e, ec, _, _ = synthetic(n_per=50)
    lv = train_levels(e, ec, seed=0, source="synthetic")
    path = tmp_path / "levels.json"
    save_levels(lv, path)
    doc = json.loads(path.read_text())
    assert doc["schema"] == SCHEMA and doc["version"] == SCHEMA_VERSION
    back = load_levels(path)
    assert back == lv and back.source == "synthetic"
    save_levels(TABLE1_PRESET, path)
    assert load_levels(path) == TABLE1_PRESET


def _write(tmp_path, doc, name="bad.json"):
    p = tmp_path / name
    p.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return p


@pytest.mark.parametrize("mutate, message", [
    (lambda d: d.pop("x"), "missing key"),
    (lambda d: d.pop("weights"), "missing key"),
    (lambda d: d.update(version=99), "version"),
    (lambda d: d.update(schema="something/else"), "schema"),
    (lambda d: d.update(x=d["x"][:4]), "has 4 centres, expected 5"),
    (lambda d: d.update(y=d["y"] + [[0.2, 0.2]]), "has 6 centres, expected 5"),
    (lambda d: d["x"].__setitem__(2, [0.05]), "pair"),
    (lambda d: d["x"].__setitem__(2, [0.05, "a"]), "non-numeric"),
    (lambda d: d["y"].__setitem__(0, [-0.01, 0.0]), "negative"),
    (lambda d: d.update(weights=[0.7, -0.3]), "weights"),
    (lambda d: d.update(x=list(reversed(d["x"]))), "not ordered"),
    (lambda d: d.update(x="nope"), "list"),
])
def test_malformed_levels_files_raise_naming_file_and_problem(tmp_path, mutate, message):
    doc = TABLE1_PRESET.to_dict()
    mutate(doc)
    p = _write(tmp_path, doc)
    with pytest.raises(ValueError) as info:
        load_levels(p)
    assert str(p) in str(info.value) and message in str(info.value)


def test_non_finite_and_invalid_json_raise(tmp_path):
    text = json.dumps(TABLE1_PRESET.to_dict()).replace("0.0611", "NaN", 1)
    p = _write(tmp_path, text, "nan.json")
    with pytest.raises(ValueError, match="non-finite") as info:
        load_levels(p)
    assert str(p) in str(info.value)
    p = _write(tmp_path, text.replace("NaN", "Infinity"), "inf.json")
    with pytest.raises(ValueError, match="non-finite"):
        load_levels(p)
    p = _write(tmp_path, "{ not json", "broken.json")
    with pytest.raises(ValueError, match="not valid JSON"):
        load_levels(p)
    p = _write(tmp_path, "[1, 2]", "list.json")
    with pytest.raises(ValueError, match="JSON object"):
        load_levels(p)


def test_missing_levels_file_raises_file_not_found(tmp_path):
    p = tmp_path / "nowhere" / "levels.json"
    with pytest.raises(FileNotFoundError, match="levels file .*nowhere.*does not exist"):
        load_levels(p)


def test_levels_constructor_validates():
    with pytest.raises(ValueError, match="non-finite"):
        Levels(x=((0.0, 0.0), (math.nan, 1.0)), y=((0.0, 0.0), (1.0, 1.0)))
    with pytest.raises(ValueError, match="x has 2 centres but y has 3"):
        Levels(x=((0.0, 0.0), (1.0, 1.0)), y=((0.0, 0.0), (1.0, 1.0), (2.0, 2.0)))


def test_train_levels_rejects_bad_data():
    with pytest.raises(ValueError, match=r"\(n, 2\)"):
        train_levels(np.zeros(10), np.zeros(10))
    with pytest.raises(ValueError, match="finite"):
        train_levels(np.full((10, 2), np.nan), np.zeros((10, 2)))
