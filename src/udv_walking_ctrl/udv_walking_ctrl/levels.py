"""Walking stability grading by K-means clustering (paper section 4.2-1, Eq. 17-18).

Each axis (X, Y) is graded separately on the magnitudes of the ZMP deviation
and its rate, ``(|ZMP_e|, |ZMP_ec|)``, into five levels, L1 "very stable" ..
L5 "destabilised" (Table 1). Offline, :func:`train_levels` clusters a data set
(the paper: 10^5 ADAMS samples, Eq. 17) into five clusters; online,
:meth:`Levels.level` returns the level whose centre is nearest under the
weighted distance of Eq. 18,

    rho_j = sqrt(0.7 (e - e_j)^2 + 0.3 (ec - ec_j)^2).

Why scaling by the square roots of the weights is Eq. 18
    With ``s = (sqrt(w_e) |e|, sqrt(w_ec) |ec|)`` and the centre scaled the
    same way, ``||s - s_j||^2 = w_e (e - e_j)^2 + w_ec (ec - ec_j)^2 =
    rho_j^2``. So (i) the assignment step of plain Euclidean K-means on the
    scaled features is the nearest-centre rule of Eq. 18, and (ii) the update
    step (cluster mean) commutes with the fixed diagonal scaling (the mean of
    scaled points is the scaled mean). Every Lloyd iteration in scaled space is
    therefore exactly the paper's weighted iteration, steps (1)-(4), and the
    centres are mapped back to physical units by dividing by ``sqrt(w)``.
    scikit-learn's :class:`~sklearn.cluster.KMeans` (``algorithm="lloyd"``,
    ``init="random"``: k data points drawn at random, as step (1) says;
    ``max_iter`` = 1000) runs on the scaled features.

Ordering: K-means numbers its clusters arbitrarily; the levels are the
clusters sorted by the weighted norm ``sqrt(w_e e_j^2 + w_ec ec_j^2)`` of
their centres (distance from the perfect state ``e = ec = 0`` under Eq. 18's
metric), smallest = L1. Table 1's centres are ordered that way on both axes.

Restarts: the paper runs one random initialisation; :func:`train_levels`
defaults to ``n_init=10`` and keeps the lowest-inertia run (each run is the
paper's procedure; a single run can settle in a poor local optimum). Pass
``n_init=1`` for the literal procedure.

Units: ``|ZMP_e|`` in m, ``|ZMP_ec|`` in m per sampling interval: the change
of ZMP_e between consecutive samples of the data set, 0.06 s apart (each 0.6 s
step sampled 10 times). The paper prints no units in Table 1; its ZMP_ec
centres (0.02-0.06) are of the size of its ZMP_e centres, as such differences
are, while a rate in m/s over the touch-down transients would be tens of
times larger. The online controller grades with the same 0.06 s difference
(``WalkingParams.grading_interval``).

Levels files (JSON, :data:`SCHEMA`, :data:`SCHEMA_VERSION`)::

    {"schema": "udv_walking_ctrl/levels", "version": 1,
     "weights": [0.7, 0.3],
     "x": [[e_1, ec_1], ..., [e_5, ec_5]],   # L1..L5, m and m per interval
     "y": [[...], ...],
     "source": "free text"}
"""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from udv_model import paper

__all__ = [
    "AXES",
    "SCHEMA",
    "SCHEMA_VERSION",
    "TABLE1_PRESET",
    "Levels",
    "load_levels",
    "save_levels",
    "train_levels",
    "weighted_features",
]

SCHEMA = "udv_walking_ctrl/levels"
SCHEMA_VERSION = 1
AXES = ("x", "y")

Centres = tuple[tuple[float, float], ...]


def _axis_index(axis: str | int) -> int:
    if axis in (0, "x", "X"):
        return 0
    if axis in (1, "y", "Y"):
        return 1
    raise ValueError(f"axis must be 'x' or 'y' (or 0, 1), got {axis!r}")


def weighted_features(e: Any, ec: Any, weights: Sequence[float] = paper.KMEANS_WEIGHTS) -> np.ndarray:
    """``(n, 2)`` features ``(sqrt(w_e) |e|, sqrt(w_ec) |ec|)``: Euclidean
    distance between them is Eq. 18's weighted distance."""
    w = _check_weights(weights, "weights")
    e = np.abs(np.asarray(e, dtype=float)).ravel()
    ec = np.abs(np.asarray(ec, dtype=float)).ravel()
    if e.shape != ec.shape:
        raise ValueError(f"e and ec must have the same length, got {e.shape} and {ec.shape}")
    return np.column_stack([math.sqrt(w[0]) * e, math.sqrt(w[1]) * ec])


@dataclass(frozen=True)
class Levels:
    """Cluster centres L1..Ln per axis (physical units) and the Eq. 18 weights.

    ``x`` and ``y`` are ``((|e|, |ec|), ...)`` ordered L1 (most stable) first.
    Construction validates: finite non-negative numbers, equal counts (>= 2)
    on both axes, positive finite weights, centres ordered by weighted norm.
    """

    x: Centres
    y: Centres
    weights: tuple[float, float] = paper.KMEANS_WEIGHTS
    source: str = ""
    _fast: tuple = field(init=False, repr=False, compare=False, hash=False)

    def __post_init__(self) -> None:
        w = _check_weights(self.weights, "weights")
        object.__setattr__(self, "weights", w)
        cx = _check_centres(self.x, "x")
        cy = _check_centres(self.y, "y")
        if len(cx) != len(cy):
            raise ValueError(f"levels: x has {len(cx)} centres but y has {len(cy)}")
        for name, c in (("x", cx), ("y", cy)):
            norms = [w[0] * e * e + w[1] * ec * ec for e, ec in c]
            if any(b <= a for a, b in itertools.pairwise(norms)):
                raise ValueError(
                    f"levels: {name} centres are not ordered L1..L{len(c)} by weighted norm "
                    f"sqrt(w_e e^2 + w_ec ec^2) (strictly increasing): {c}")
        object.__setattr__(self, "x", cx)
        object.__setattr__(self, "y", cy)
        # Fast path: per axis a flat list (e_j, ec_j) and the weights.
        object.__setattr__(self, "_fast", (tuple(cx), tuple(cy)))

    @property
    def n_levels(self) -> int:
        """Number of levels (centres per axis)."""
        return len(self.x)

    def centres(self, axis: str | int) -> np.ndarray:
        """``(n_levels, 2)`` centres of an axis, L1 first, physical units."""
        return np.array(self._fast[_axis_index(axis)], dtype=float)

    def level(self, axis: str | int, e: float, ec: float) -> int:
        """Level 1..n of one sample: nearest centre under Eq. 18 (signs ignored).

        Plain Python over the centres (about a microsecond). Ties go to the
        lower (more stable) level. Non-finite input raises ``ValueError``.
        """
        i = 0 if axis == "x" else 1 if axis == "y" else _axis_index(axis)
        e = abs(float(e))
        ec = abs(float(ec))
        if not (e < math.inf and ec < math.inf):  # also catches NaN
            raise ValueError(f"level(): e and ec must be finite, got {e!r}, {ec!r}")
        we, wec = self.weights
        best = 0
        best_d = math.inf
        for j, (ce, cec) in enumerate(self._fast[i]):
            de = e - ce
            dc = ec - cec
            d = we * de * de + wec * dc * dc
            if d < best_d:
                best_d = d
                best = j
        return best + 1

    def level_array(self, axis: str | int, e: Any, ec: Any) -> np.ndarray:
        """Vectorised :meth:`level` (integer array, 1..n)."""
        s = weighted_features(e, ec, self.weights)
        c = weighted_features(self.centres(axis)[:, 0], self.centres(axis)[:, 1], self.weights)
        d2 = ((s[:, None, :] - c[None, :, :]) ** 2).sum(axis=2)
        return np.argmin(d2, axis=1) + 1

    def to_dict(self) -> dict[str, Any]:
        """The levels-file layout (module docstring) that :meth:`from_dict` reads back."""
        return {"schema": SCHEMA, "version": SCHEMA_VERSION,
                "weights": list(self.weights),
                "x": [list(c) for c in self.x], "y": [list(c) for c in self.y],
                "source": self.source}

    @classmethod
    def from_dict(cls, doc: Any, n_levels: int | None = paper.KMEANS_LEVELS,
                  where: str = "levels") -> Levels:
        """Build from :meth:`to_dict`'s layout; ``ValueError`` names the problem."""
        if not isinstance(doc, dict):
            raise ValueError(f"{where}: top level must be a JSON object, got {type(doc).__name__}")
        missing = [k for k in ("schema", "version", "weights", "x", "y") if k not in doc]
        if missing:
            raise ValueError(f"{where}: missing key(s) {', '.join(missing)}")
        if doc["schema"] != SCHEMA:
            raise ValueError(f"{where}: schema is {doc['schema']!r}, expected {SCHEMA!r}")
        if doc["version"] != SCHEMA_VERSION or isinstance(doc["version"], bool):
            raise ValueError(f"{where}: unsupported schema version {doc['version']!r} "
                             f"(this reader knows version {SCHEMA_VERSION})")
        for axis in AXES:
            c = doc[axis]
            if not isinstance(c, list):
                raise ValueError(f"{where}: '{axis}' must be a list of [e, ec] pairs")
            if n_levels is not None and len(c) != n_levels:
                raise ValueError(f"{where}: '{axis}' has {len(c)} centres, expected {n_levels}")
        source = doc.get("source", "")
        if not isinstance(source, str):
            raise ValueError(f"{where}: 'source' must be a string")
        try:
            return cls(x=doc["x"], y=doc["y"], weights=doc["weights"], source=source)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{where}: {exc}") from None


def _check_weights(weights: Any, name: str) -> tuple[float, float]:
    try:
        w = tuple(float(v) for v in weights)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be two positive finite numbers, got {weights!r}") from None
    if len(w) != 2 or not all(math.isfinite(v) and v > 0.0 for v in w) or isinstance(weights, str):
        raise ValueError(f"{name} must be two positive finite numbers, got {weights!r}")
    return w  # type: ignore[return-value]


def _check_centres(centres: Any, name: str) -> Centres:
    if isinstance(centres, (str, bytes)) or not isinstance(centres, Sequence):
        raise ValueError(f"{name} centres must be a sequence of (e, ec) pairs, got {centres!r}")
    out = []
    for j, c in enumerate(centres):
        if isinstance(c, (str, bytes)) or not isinstance(c, Sequence) or len(c) != 2:
            raise ValueError(f"{name} centre L{j + 1} must be an (e, ec) pair, got {c!r}")
        pair = []
        for v in c:
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
                raise ValueError(f"{name} centre L{j + 1} has a non-numeric value {v!r}")
            v = float(v)
            if not math.isfinite(v):
                raise ValueError(f"{name} centre L{j + 1} has a non-finite value {v!r}")
            if v < 0.0:
                raise ValueError(f"{name} centre L{j + 1} has a negative value {v!r} "
                                 "(centres are magnitudes |ZMP_e|, |ZMP_ec|)")
            pair.append(v)
        out.append((pair[0], pair[1]))
    if len(out) < 2:
        raise ValueError(f"{name} needs at least 2 centres, got {len(out)}")
    return tuple(out)


#: Table 1 of the paper: X from columns 0, 1 and Y from columns 2, 3.
TABLE1_PRESET = Levels(
    x=tuple((row[0], row[1]) for row in paper.TABLE1),
    y=tuple((row[2], row[3]) for row in paper.TABLE1),
    weights=paper.KMEANS_WEIGHTS,
    source="paper Table 1",
)


def train_levels(e: Any, ec: Any, n_levels: int = paper.KMEANS_LEVELS,
                 weights: Sequence[float] = paper.KMEANS_WEIGHTS, seed: int = 0,
                 max_iter: int = paper.KMEANS_MAX_ITER, n_init: int = 10,
                 source: str = "") -> Levels:
    """Cluster ZMP deviations into ``n_levels`` levels per axis (section 4.2-1).

    ``e`` and ``ec``: ``(n, 2)`` arrays, columns X and Y, of the deviation
    ``ZMP - ZMP_d`` [m] and its change over the sampling interval [m] (signs are dropped: the paper
    clusters magnitudes). Returns the centres in physical units, ordered
    L1..Ln by weighted norm (module docstring).
    """
    from sklearn.cluster import KMeans  # heavy import, offline use only
    from threadpoolctl import threadpool_limits  # a scikit-learn dependency

    e = np.asarray(e, dtype=float)
    ec = np.asarray(ec, dtype=float)
    if e.ndim != 2 or e.shape[1] != 2 or e.shape != ec.shape:
        raise ValueError(f"e and ec must both be (n, 2) arrays (columns X, Y), got "
                         f"{e.shape} and {ec.shape}")
    if not (np.isfinite(e).all() and np.isfinite(ec).all()):
        raise ValueError("e and ec must be finite")
    if int(n_levels) != n_levels or n_levels < 2:
        raise ValueError(f"n_levels must be an integer >= 2, got {n_levels!r}")
    if e.shape[0] < n_levels:
        raise ValueError(f"need at least n_levels = {n_levels} samples, got {e.shape[0]}")
    w = _check_weights(weights, "weights")
    sw = np.sqrt(np.asarray(w))
    per_axis = []
    for i in range(2):
        feats = weighted_features(e[:, i], ec[:, i], w)
        km = KMeans(n_clusters=int(n_levels), init="random", n_init=int(n_init),
                    max_iter=int(max_iter), tol=0.0, algorithm="lloyd",
                    random_state=seed + i)
        # One thread: the data are two columns, and on a busy machine
        # scikit-learn's OpenMP threads fight for the cores (measured: 34 s
        # with the default pool against 8 s with one, 100,000 samples).
        with threadpool_limits(limits=1):
            km.fit(feats)
        centres = km.cluster_centers_ / sw  # back to physical units
        order = np.argsort((km.cluster_centers_ ** 2).sum(axis=1), kind="stable")
        per_axis.append(tuple((float(c[0]), float(c[1])) for c in centres[order]))
    return Levels(x=per_axis[0], y=per_axis[1], weights=w,
                  source=source or f"train_levels(n={e.shape[0]}, seed={seed})")


def save_levels(levels: Levels, path: str | Path) -> None:
    """Write a levels file (JSON, :data:`SCHEMA` version :data:`SCHEMA_VERSION`)."""
    Path(path).write_text(json.dumps(levels.to_dict(), indent=2, allow_nan=False) + "\n")


def load_levels(path: str | Path, n_levels: int | None = paper.KMEANS_LEVELS) -> Levels:
    """Read a levels file.

    Raises ``FileNotFoundError`` if it does not exist and ``ValueError``
    naming the file and the problem if it is not valid JSON, has the wrong
    schema or version, misses keys, has the wrong number of centres
    (``n_levels``; None accepts any count >= 2), non-finite or negative
    numbers, or centres not ordered L1..Ln.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise FileNotFoundError(f"levels file {path} does not exist") from None
    except OSError as exc:
        raise ValueError(f"levels file {path} cannot be read: {exc}") from None

    def _no_constants(name: str) -> float:
        raise ValueError(f"levels file {path}: non-finite number {name} in JSON")

    try:
        doc = json.loads(text, parse_constant=_no_constants)
    except json.JSONDecodeError as exc:
        raise ValueError(f"levels file {path} is not valid JSON: {exc}") from None
    return Levels.from_dict(doc, n_levels=n_levels, where=f"levels file {path}")
