"""binjax.classify (paper 003): each classifier against scikit-learn on the same data (LDA
eigen solver, brute-force k-NN, the perceptron) or a plain-python transcription (Hart's
condensed NN); the MLP head, the MSR filter and the decision rules against synthetic truth;
bad input; vmap == loop and jit == eager."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from sklearn.datasets import load_iris
from sklearn.discriminant_analysis import LinearDiscriminantAnalysis
from sklearn.linear_model import Perceptron as SkPerceptron
from sklearn.neighbors import KNeighborsClassifier

from binjax import classify as C
from binjax.errors import InputError


# ------------------------------------------------------------------ data
def iris():
    return load_iris(return_X_y=True)


def five_class(seed: int = 3):
    """Five gaussian classes A..E (labels 0..4) in 6 features, a shared random covariance,
    unequal class sizes (so the priors differ), overlapping (about 4 % misclassified)."""
    rng = np.random.default_rng(seed)
    sizes = [30, 45, 25, 40, 35]
    A = np.eye(6) + 0.4 * rng.normal(size=(6, 6))
    means = rng.normal(scale=0.7, size=(5, 6))  # overlapping classes: some uncertain objects
    blocks = [rng.normal(size=(n, 6)) @ A.T + m for n, m in zip(sizes, means, strict=True)]
    X = np.concatenate(blocks)
    y = np.repeat(np.arange(5), sizes)
    return X, y


def rings(seed: int = 0, n: int = 80):
    """Two concentric rings (r = 1 and 2, noise 0.1): no line separates them."""
    rng = np.random.default_rng(seed)
    r = np.concatenate([rng.normal(1.0, 0.1, n), rng.normal(2.0, 0.1, n)])
    a = rng.uniform(0.0, 2.0 * np.pi, 2 * n)
    return np.stack([r * np.cos(a), r * np.sin(a)], 1), np.repeat([0, 1], n)


def unit_columns(A):
    return A / np.linalg.norm(A, axis=0, keepdims=True)


# ------------------------------------------------------------------ Fisher LDA
@pytest.mark.parametrize("data", [iris, five_class])
@pytest.mark.parametrize("shrinkage", [None, 0.2])
def test_lda_matches_sklearn_eigen(data, shrinkage):
    X, y = data()
    sk = LinearDiscriminantAnalysis(solver="eigen", shrinkage=shrinkage).fit(X, y)
    m = C.fit_lda(X, y, shrinkage=shrinkage)
    A, B = np.asarray(C.transform_lda(m, X)), sk.transform(X)
    assert A.shape == B.shape == (X.shape[0], len(np.unique(y)) - 1)
    cos = np.abs(np.sum(unit_columns(A) * unit_columns(B), axis=0))
    assert np.all(cos > 1 - 1e-9), cos
    np.testing.assert_array_equal(np.asarray(C.predict_lda(m, X)), sk.predict(X))
    np.testing.assert_allclose(C.decision_lda(m, X), sk.decision_function(X), atol=1e-8)
    np.testing.assert_allclose(C.proba_lda(m, X), sk.predict_proba(X), atol=1e-10)
    np.testing.assert_allclose(m.coef, sk.coef_, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(m.priors, sk.priors_, rtol=1e-15)
    np.testing.assert_allclose(m.covariance, sk.covariance_, atol=1e-12)


def test_lda_binary_matches_sklearn():
    X, y = iris()
    X, y = X[y > 0], y[y > 0]
    sk = LinearDiscriminantAnalysis(solver="eigen").fit(X, y)
    m = C.fit_lda(X, y)
    s = np.asarray(C.decision_lda(m, X))
    np.testing.assert_allclose(s[:, 1] - s[:, 0], sk.decision_function(X), atol=1e-8)
    np.testing.assert_allclose(m.coef[1] - m.coef[0], sk.coef_[0], rtol=1e-9)
    np.testing.assert_array_equal(np.asarray(C.predict_lda(m, X)), sk.predict(X))


# ------------------------------------------------------------------ nearest neighbours
@pytest.mark.parametrize("k", [1, 3, 4])
def test_knn_matches_sklearn_brute(k):
    X, y = five_class()
    rng = np.random.default_rng(1)
    train = rng.permutation(len(y))[:120]
    test = np.setdiff1d(np.arange(len(y)), train)
    sk = KNeighborsClassifier(k, algorithm="brute").fit(X[train], y[train])
    m = C.fit_knn(X[train], y[train], k=k)
    np.testing.assert_array_equal(np.asarray(C.predict_knn(m, X[test])), sk.predict(X[test]))


def test_knn_ties_lowest_index_as_sklearn():
    X = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0], [0.0, 0.0]])
    y = np.array([2, 1, 0, 1, 0])
    q = np.array([[0.5, 0.5], [0.0, 0.0], [0.5, 0.0], [0.2, 0.1]])
    for k in (1, 2, 3):
        sk = KNeighborsClassifier(k, algorithm="brute").fit(X, y).predict(q)
        np.testing.assert_array_equal(np.asarray(C.predict_knn(C.fit_knn(X, y, k=k), q)), sk)


def hart_python(X, y):
    """Hart (1968), transcribed: STORE = [first sample]; pass over the samples in order,
    moving every one 1-NN on STORE misclassifies into STORE; repeat over GRABBAG until a
    pass moves none. Ties: lowest training index."""
    store, grabbag = [0], []
    for i in range(1, len(y)):
        (grabbag, store)[int(y[nn(X, store, i)] != y[i])].append(i)
    moved = True
    while moved and grabbag:
        moved, rest = False, []
        for i in grabbag:
            if y[nn(X, store, i)] != y[i]:
                store.append(i)
                moved = True
            else:
                rest.append(i)
        grabbag = rest
    return sorted(store)


def nn(X, store, i):
    best, best_d = None, np.inf
    for j in sorted(store):
        d = float(np.sum((X[j] - X[i]) ** 2))
        if d < best_d:
            best, best_d = j, d
    return best


@pytest.mark.parametrize("data", ["blobs", "iris"])
def test_condensed_nn_is_harts_rule(data):
    if data == "blobs":  # two well separated classes
        rng = np.random.default_rng(5)
        X = np.concatenate([rng.normal(0, 1, (60, 3)), rng.normal(6, 1, (60, 3))])
        y = np.repeat([0, 1], 60)
        order = rng.permutation(120)
        X, y = X[order], y[order]
    else:
        X, y = iris()
    m = C.fit_condensed_nn(X, y)
    np.testing.assert_array_equal(np.asarray(m.index), hart_python(X, y))
    np.testing.assert_array_equal(np.asarray(C.predict_knn(m, X)), y)
    assert m.X.shape[0] < X.shape[0]
    if data == "blobs":
        assert m.X.shape[0] <= 10


# ------------------------------------------------------------------ perceptron
@pytest.mark.parametrize(
    "opts",
    [
        dict(max_iter=25, tol=None),
        dict(max_iter=40, tol=None, eta0=0.1),
        dict(max_iter=1000, tol=1e-3),
        dict(max_iter=25, tol=None, fit_intercept=False),
    ],
)
def test_perceptron_binary_matches_sklearn(opts):
    X, y = iris()
    X, y = X[y > 0], y[y > 0]  # versicolor vs virginica: not separable, every epoch updates
    sk = SkPerceptron(shuffle=False, **opts).fit(X, y)
    m = C.fit_perceptron(X, y, **opts)
    np.testing.assert_allclose(m.coef, sk.coef_, rtol=0, atol=1e-10)
    np.testing.assert_allclose(m.intercept, sk.intercept_, rtol=0, atol=1e-10)
    assert int(m.n_iter) == sk.n_iter_
    np.testing.assert_array_equal(np.asarray(C.predict_perceptron(m, X)), sk.predict(X))
    np.testing.assert_allclose(C.decision_perceptron(m, X)[:, 0], sk.decision_function(X))


@pytest.mark.parametrize("opts", [dict(max_iter=30, tol=None), dict(max_iter=1000, tol=1e-3)])
def test_perceptron_multiclass_matches_sklearn(opts):
    X, y = iris()
    sk = SkPerceptron(shuffle=False, **opts).fit(X, y)
    m = C.fit_perceptron(X, y, **opts)
    np.testing.assert_array_equal(np.asarray(C.predict_perceptron(m, X)), sk.predict(X))
    np.testing.assert_allclose(m.coef, sk.coef_, rtol=0, atol=1e-10)  # one-vs-all, each exact
    np.testing.assert_allclose(m.intercept, sk.intercept_, rtol=0, atol=1e-10)
    assert int(m.n_iter) == sk.n_iter_


# ------------------------------------------------------------------ MLP head (Fig. 8)
@pytest.fixture(scope="module")
def ring_head():
    X, y = rings()
    return C.fit_mlp_classifier(jax.random.key(0), X, y, n_hidden=6, max_steps=80)


def test_mlp_head_beats_lda_on_rings(ring_head):
    X, y = rings()
    head = ring_head
    acc_mlp = np.mean(np.asarray(C.predict_mlp(head, X)) == y)
    acc_lda = np.mean(np.asarray(C.predict_lda(C.fit_lda(X, y), X)) == y)
    Xt, yt = rings(seed=1)  # fresh draw of the same rings
    acc_test = np.mean(np.asarray(C.predict_mlp(head, Xt)) == yt)
    assert acc_lda < 0.7 and acc_mlp > 0.97 and acc_test > 0.95, (acc_lda, acc_mlp, acc_test)


# ------------------------------------------------------------------ MSR filter
def ultrasonic_windows(seed: int = 7, n_windows: int = 40, truth: float = 69.0):
    """Windows of 10 reads at 2 Hz: truth + N(0, 1 ns), 2 or 3 impulse outliers (20-30 %) of
    +-20..200 ns at random places; the signs drawn mostly positive so the mean is biased."""
    rng = np.random.default_rng(seed)
    reads = truth + rng.normal(0.0, 1.0, (n_windows, 10))
    outlier = np.zeros((n_windows, 10), bool)
    for w in range(n_windows):
        idx = rng.choice(10, size=rng.integers(2, 4), replace=False)
        sign = np.where(rng.uniform(size=idx.size) < 0.8, 1.0, -1.0)
        reads[w, idx] += sign * rng.uniform(20.0, 200.0, idx.size)
        outlier[w, idx] = True
    return reads, outlier


def test_msr_filter_rejects_impulses():
    reads, outlier = ultrasonic_windows()
    res = jax.vmap(C.msr_filter)(reads)
    err_msr = np.abs(np.asarray(res.estimate) - 69.0)
    err_mean = np.abs(reads.mean(axis=1) - 69.0)
    assert err_msr.max() < 2.0, err_msr.max()
    assert np.median(err_mean) >= 10.0, np.median(err_mean)
    # every outlier rejected; at most one good read lost per window
    accepted = np.asarray(res.accepted)
    assert not np.any(accepted & outlier)
    assert np.all(np.sum(~accepted & ~outlier, axis=1) <= 1)
    # the paper's sheet: one window, plain mean >= 10 ns off, MSR within 2 ns
    w = int(np.argmax(err_mean))
    assert err_mean[w] >= 10.0 and err_msr[w] < 2.0


def test_msr_filter_edge_cases():
    r = C.msr_filter(jnp.array([69.0, np.nan, 69.5, 68.8, 300.0, 69.2]))
    assert np.asarray(r.accepted).tolist() == [True, False, True, True, False, True]
    assert abs(float(r.estimate) - np.mean([69.0, 69.5, 68.8, 69.2])) < 1e-12
    assert np.isnan(float(C.msr_filter(jnp.full(10, np.nan)).estimate))
    with pytest.raises(InputError, match="n >= 1"):
        C.msr_filter(jnp.zeros(0))
    with pytest.raises((InputError, TypeError)):  # TypeError: jaxtyping's check under pytest
        C.msr_filter(jnp.zeros((2, 10)))
    with pytest.raises(InputError, match="max_slew"):
        C.msr_filter(jnp.zeros(10), max_slew=0.0)


# ------------------------------------------------------------------ decision cost, behaviour
def test_decision_cost_against_sklearn_geometry():
    X, y = five_class()
    sk = LinearDiscriminantAnalysis(solver="eigen").fit(X, y)
    m = C.fit_lda(X, y)
    Z, MZ = sk.transform(X), sk.transform(sk.means_)
    D = np.linalg.norm(Z[:, None, :] - MZ[None], axis=-1)
    c = sk.predict(X)
    rival = np.where(np.arange(5)[None] == c[:, None], np.inf, D).min(1)
    ref = rival / D[np.arange(len(c)), c]
    np.testing.assert_allclose(C.decision_cost(m, X), ref, rtol=1e-9)
    dec = C.decide(m, X, class_behaviour=[C.BETA, C.BETA, C.GAMMA, C.GAMMA, C.GAMMA])
    expect = np.where(ref < 1.2, C.ALPHA, np.where(c < 2, C.BETA, C.GAMMA))
    np.testing.assert_array_equal(np.asarray(dec.behaviour), expect)
    np.testing.assert_array_equal(np.asarray(dec.label), c)
    assert 0 < np.sum(expect == C.ALPHA) < len(c)


def test_odds_cost_against_sklearn_posteriors():
    X, y = iris()
    sk = LinearDiscriminantAnalysis(solver="eigen").fit(X, y)
    logP = np.sort(sk.predict_log_proba(X), axis=1)
    odds = np.exp(logP[:, -1] - logP[:, -2])
    sure = odds > 1e12  # sklearn clips its log-probabilities: compare the moderate odds
    got = np.asarray(C.decision_cost(C.fit_lda(X, y), X, kind="odds"))
    np.testing.assert_allclose(got[~sure], odds[~sure], rtol=1e-8)
    assert np.all(got[sure] > 1e12) and np.sum(~sure) > 20


def test_decide_border_and_centre():
    X, y = iris()
    X, y = X[y > 0], y[y > 0]
    m = C.fit_lda(X, y)
    # a point at a class mean is certain; the mean of the two class means is on the border
    # in the discriminant space (equal priors: 50 / 50)
    mid = 0.5 * (np.asarray(m.means[0]) + np.asarray(m.means[1]))
    cost = np.asarray(C.decision_cost(m, np.stack([np.asarray(m.means[0]), mid])))
    assert np.isinf(cost[0]) and abs(cost[1] - 1.0) < 1e-9
    dec = C.decide(m, np.stack([mid, np.asarray(m.means[1])]))
    assert np.asarray(dec.behaviour).tolist() == [C.ALPHA, C.GAMMA]


# ------------------------------------------------------------------ fusion, cells
def test_fuse_rules():
    A, B, G, N = C.ALPHA, C.BETA, C.GAMMA, C.NO_ACTION
    nan = np.nan
    cases = [  # label, behaviour, delay (ns), expected
        (0, A, 69.0, C.PAPER),  # the paper's example: cost 1.01 < 1.2, then 69 ns
        (3, A, 69.0, C.PAPER),  # uncertain: the ultrasound decides
        (0, A, 400.0, C.NON_PAPER),
        (0, A, nan, C.REJECT),  # uncertain and not measured
        (0, B, nan, C.PAPER),  # confident paper
        (3, G, nan, C.NON_PAPER),  # confident non-paper
        (0, G, 69.0, C.PAPER),  # confirmed
        (0, G, 400.0, C.REJECT),  # contradicted
        (3, G, 69.0, C.REJECT),
        (-1, A, 69.0, C.REJECT),  # unknown never paper
        (0, N, 69.0, C.REJECT),
        (7, G, 69.0, C.REJECT),  # a label the model never saw (known_labels)
    ]
    label, beh, delay, expect = (np.array(v) for v in zip(*cases, strict=True))
    out = C.fuse(label, beh, delay, paper_labels=jnp.array([0, 1]), known_labels=np.arange(5))
    np.testing.assert_array_equal(np.asarray(out), expect)
    lo, hi = C.PAPER_DELAY_WINDOW_NS
    assert lo < 69.0 < hi
    np.testing.assert_allclose(C.delay_window_ns((0.1, 0.2), (1000.0, 2000.0)), (50.0, 200.0))
    with pytest.raises(InputError):
        C.delay_window_ns((0.2, 0.1), (1000.0, 2000.0))


def test_end_to_end_nan_object_is_never_paper():
    X, y = five_class()
    m = C.fit_lda(X, y)
    Xq = np.array(X[:3])
    Xq[1, 2] = np.nan
    dec = C.decide(m, Xq)
    assert int(dec.label[1]) == C.UNKNOWN and int(dec.behaviour[1]) == C.NO_ACTION
    delays = jnp.array([69.0, 69.0, np.nan])
    out = np.asarray(C.fuse(dec.label, dec.behaviour, delays, paper_labels=np.arange(5)))
    assert out[1] == C.REJECT


@pytest.mark.parametrize(
    "footprint, n, on",
    [
        ((300.0, 210.0), 4, [1, 1, 1, 1]),  # A4 sheet
        ((150.0, 80.0), 2, [1, 1, 0, 0]),
        ((80.0, 150.0), 2, [1, 1, 0, 0]),  # either order
        ((100.0, 70.0), 1, [1, 0, 0, 0]),
        ((50.0, 200.0), 0, [0, 0, 0, 0]),  # narrower than a cell
        ((np.nan, 100.0), 0, [0, 0, 0, 0]),
    ],
)
def test_choose_cells(footprint, n, on):
    g = C.choose_cells(jnp.array(footprint))
    assert int(g.n_cells) == n
    assert np.asarray(g.on).astype(int).tolist() == on
    # geometry: every active cell lies inside the object, the active cells centred on it
    a, b = C.CELL_MM
    L, W = max(footprint), min(footprint)
    centres = np.array([[-a / 2, -b / 2], [a / 2, -b / 2], [-a / 2, b / 2], [a / 2, b / 2]])
    act = centres[np.asarray(g.on)] + np.asarray(g.offset_mm)
    if n:
        assert np.all(np.abs(act[:, 0]) + a / 2 <= L / 2 + 1e-9)
        assert np.all(np.abs(act[:, 1]) + b / 2 <= W / 2 + 1e-9)
        np.testing.assert_allclose(act.mean(0), 0.0, atol=1e-12)


def test_choose_cells_column_pair():
    g = C.choose_cells(jnp.array([130.0, 125.0]), cell_mm=(80.0, 60.0))  # L < 2a, W >= 2b
    assert np.asarray(g.on).tolist() == [True, False, True, False]
    np.testing.assert_allclose(g.offset_mm, [40.0, 0.0])


# ------------------------------------------------------------------ bad input
def test_bad_input():
    X, y = iris()
    with pytest.raises(InputError, match="at least 2"):
        C.fit_lda(X, np.zeros(len(y), int))
    for fit in (C.fit_lda, C.fit_knn, C.fit_condensed_nn, C.fit_perceptron):
        Xn = X.copy()
        Xn[4, 1] = np.nan
        with pytest.raises(InputError, match="non-finite"):
            fit(Xn, y)
        with pytest.raises((InputError, TypeError)):  # TypeError: jaxtyping's N check
            fit(X, y[:-1])
    with pytest.raises(InputError, match=">= 0"):
        C.fit_knn(X, y - 1)
    with pytest.raises((InputError, TypeError), match="integer|Int"):
        C.fit_perceptron(X, y + 0.5)
    Xc = np.concatenate([X, np.ones((len(y), 1))], axis=1)  # a constant feature
    with pytest.raises(InputError, match="shrinkage"):
        C.fit_lda(Xc, y)
    m = C.fit_lda(Xc, y, shrinkage=0.1)  # the fix the message names
    sk = LinearDiscriminantAnalysis(solver="eigen", shrinkage=0.1).fit(Xc, y)
    np.testing.assert_array_equal(np.asarray(C.predict_lda(m, Xc)), sk.predict(Xc))
    lda, knn, per = C.fit_lda(X, y), C.fit_knn(X, y), C.fit_perceptron(X, y, max_iter=5)
    for pred, model in ((C.predict_lda, lda), (C.predict_knn, knn), (C.predict_perceptron, per)):
        with pytest.raises(InputError, match="fitted on 4 features"):
            pred(model, X[:, :3])
        Xn = X[:3].copy()
        Xn[0, 0] = np.nan
        assert np.asarray(pred(model, Xn)).tolist()[0] == C.UNKNOWN
    with pytest.raises(InputError, match="one behaviour per class"):
        C.decide(lda, X, class_behaviour=[C.BETA, C.GAMMA])
    with pytest.raises(InputError, match="BETA"):
        C.decide(lda, X, class_behaviour=[C.ALPHA, C.GAMMA, C.GAMMA])
    with pytest.raises(InputError, match="kind"):
        C.decision_cost(lda, X, kind="ratio")
    with pytest.raises((InputError, TypeError)):  # TypeError: jaxtyping's N check
        C.fuse(jnp.zeros(3, int), jnp.zeros(2, int), jnp.zeros(3), paper_labels=jnp.array([0]))


# ------------------------------------------------------------------ jit == eager, vmap == loop
def test_jit_and_vmap(ring_head):
    X, y = iris()
    Xq = jnp.asarray(X[::30])
    lda = C.fit_lda(X, y)
    models = {
        "lda": (C.predict_lda, lda),
        "knn": (C.predict_knn, C.fit_knn(X, y, k=3)),
        "perceptron": (C.predict_perceptron, C.fit_perceptron(X, y, max_iter=10, tol=None)),
        "cost": (C.decision_cost, lda),
    }
    for name, (fn, model) in models.items():
        eager = np.asarray(fn(model, Xq))
        np.testing.assert_allclose(jax.jit(fn)(model, Xq), eager, rtol=1e-13, err_msg=name)
        vm = np.asarray(jax.vmap(fn, in_axes=(None, 0))(model, Xq))
        loop = np.stack([np.asarray(fn(model, x)) for x in Xq])
        np.testing.assert_allclose(vm, eager, rtol=1e-13, err_msg=name)
        np.testing.assert_allclose(loop, eager, rtol=1e-13, err_msg=name)
    Xr, head = rings(n=5)[0], ring_head
    eager = np.asarray(C.decision_mlp(head, Xr))
    np.testing.assert_allclose(jax.jit(C.decision_mlp)(head, Xr), eager, rtol=1e-13)
    loop = np.stack([np.asarray(C.decision_mlp(head, x)) for x in Xr])
    np.testing.assert_allclose(loop, eager, rtol=1e-13)
    reads, _ = ultrasonic_windows(n_windows=4)
    vm = jax.vmap(C.msr_filter)(reads).estimate
    loop = [float(C.msr_filter(r).estimate) for r in reads]
    np.testing.assert_allclose(vm, loop, rtol=1e-15)
    np.testing.assert_allclose(jax.jit(C.msr_filter)(reads[0]).estimate, loop[0], rtol=1e-15)
    feet = jnp.array([[300.0, 210.0], [150.0, 80.0], [100.0, 70.0], [10.0, 10.0]])
    vm = jax.vmap(C.choose_cells)(feet)
    for i, f in enumerate(feet):
        g = jax.jit(C.choose_cells)(f)
        assert np.array_equal(vm.on[i], g.on) and int(vm.n_cells[i]) == int(g.n_cells)
    dec = C.decide(lda, Xq)
    delays = jnp.linspace(40.0, 100.0, Xq.shape[0])
    fuse = jax.jit(lambda lab, b, d: C.fuse(lab, b, d, paper_labels=jnp.array([0])))
    np.testing.assert_array_equal(
        fuse(dec.label, dec.behaviour, delays),
        C.fuse(dec.label, dec.behaviour, delays, paper_labels=jnp.array([0])),
    )
