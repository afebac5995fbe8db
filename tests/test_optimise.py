"""The optimisers: AdaGrad-FD is Algorithm 1, sequential == vmap, Table 3's structure in sample,
Gauss-Newton / Levenberg-Marquardt on noise-free direct data, Levenberg-Marquardt against
AdaGrad-FD with noise, clean stops on non-finite losses, bad options."""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from kfjax import ConfigError
from kfjax.objective.loss import build_loss_data, loss_jit
from kfjax.optimise import AdaGradFD, minimise_loss, run_solver
from kfjax.sim import ImuErrorModel, simulate_paper
from kfjax.studies.study import QUICK_SCALE, simulate_study_data, study_noise, table3_study

TRUE_X = np.array([0.01, -0.02, 0.03, 50.0, -40.0, 30.0])  # deg/h, micro-g


class Quadratic(eqx.Module):
    """F(y) = sqrt(sum a (y - c)^2 + 1): a smooth bowl with a known minimiser c."""

    a: jax.Array
    c: jax.Array

    @property
    def size(self):
        return self.a.shape[0]

    def loss(self, y):
        return jnp.sqrt(jnp.sum(self.a * (y - self.c) ** 2) + 1.0)


def reference_adagrad_fd(f, x0, eta, eps, n_iter):
    """The paper's Algorithm 1 written out (squared-gradient accumulator, G_0 = 0)."""
    x = np.array(x0, float)
    G = np.zeros_like(x)
    xs = [x.copy()]
    for _ in range(n_iter):
        h = eta / np.sqrt(G + eps)
        f0 = f(x)
        g = np.empty_like(x)
        for i in range(x.size):
            e = np.zeros_like(x)
            e[i] = h[i]
            g[i] = (f(x + e) - f0) / h[i]
        G = G + g**2
        x = x - eta / np.sqrt(G + eps) * g
        xs.append(x.copy())
    return np.array(xs)


def test_adagrad_fd_is_algorithm_1_on_a_quadratic():
    q = Quadratic(a=jnp.array([1.0, 4.0, 0.25, 2.0, 9.0, 0.5]),
                  c=jnp.array([0.3, -0.2, 0.1, 1.5, -0.7, 0.05]))
    def f(y):
        return float(np.sqrt(np.sum(np.asarray(q.a) * (y - np.asarray(q.c)) ** 2) + 1.0))

    ref = reference_adagrad_fd(f, np.zeros(6), 0.005, 1e-8, 60)
    # a larger eta as well, so that the iterates travel
    ref_big = reference_adagrad_fd(f, np.zeros(6), 0.2, 1e-8, 60)
    out = {}
    for fd in ("sequential", "vmap"):
        for eta, r in ((0.005, ref), (0.2, ref_big)):
            res = run_solver(AdaGradFD(eta=eta, fd=fd), q, jnp.zeros(6), method="adagrad-fd",
                             max_steps=60)
            np.testing.assert_allclose(res.y_history, r, rtol=0, atol=1e-12)
            assert res.evaluations["loss"] == 7 * 60 + 1
            out[fd, eta] = res.y_history
    np.testing.assert_allclose(out["sequential", 0.2], out["vmap", 0.2], rtol=0, atol=1e-12)
    # and it descends
    assert f(ref_big[-1]) < 0.9 * f(ref_big[0])


@pytest.fixture(scope="module")
def noisy():
    """Quick paper-IMU data (5 min calibration, 10 min navigation, KF and navigation at 2 Hz)."""
    cal, nav, nav2, x_true = simulate_study_data(0, "paper", QUICK_SCALE)
    kw = dict(init="truth", kf_rate_hz=2.0, nav_rate_hz=2.0, noise=study_noise(cal, "paper"))
    data, cfg = build_loss_data(cal, nav, **kw)
    return data, cfg, x_true


def test_sequential_and_vmap_fd_agree_on_F(noisy):
    """On the real F the 7 evaluations agree batched or one by one to 1e-12 relative; the
    iterates then agree to the round-off that a forward difference amplifies (F's last-bit
    differences between the two XLA programs divided by steps of 1e-2..1e-6 scaled units)."""
    from kfjax.optimise import problem_for
    from kfjax.optimise.adagrad_fd import forward_difference

    data, cfg, _ = noisy
    p = problem_for(data, cfg)
    y, h = jnp.asarray(0.5 * TRUE_X), jnp.array([1e-3, 1e-3, 1e-3, 1.0, 1.0, 1.0])
    fds = {fd: eqx.filter_jit(lambda p, y, h, fd=fd: forward_difference(p.loss, y, h, fd))(p, y, h)
           for fd in ("sequential", "vmap")}
    np.testing.assert_allclose(fds["sequential"][0], fds["vmap"][0], rtol=1e-12)
    a = minimise_loss(data, cfg, "adagrad-fd", max_steps=8, fd="sequential")
    b = minimise_loss(data, cfg, "adagrad-fd", max_steps=8, fd="vmap")
    np.testing.assert_allclose(a.loss_history_m, b.loss_history_m, rtol=1e-10)
    np.testing.assert_allclose(a.y_history, b.y_history, rtol=1e-6, atol=1e-10)


@pytest.fixture(scope="module")
def table3(noisy):
    data, cfg, _ = noisy
    return table3_study(data, cfg, max_steps=20, ls_max_steps=10,
                        reach_methods=("levenberg-marquardt",))


def test_table3_structure_in_sample(table3):
    """Same iteration-0 loss for every method; line search never increases F and ends no worse
    than fixed-step gradient descent, AdaGrad below gradient descent; and why AdaGrad
    (eta = 0.005) is slow on this F: each coordinate can move at most 2 eta sqrt(K) in K
    iterations (sum_k g_k / sqrt(sum_j<=k g_j^2) <= 2 sqrt(K)), 0.045 scaled units after 20
    iterations (0.7 after 5000), while F wants the unobservable gyro moved by tenths of a deg/h.
    (After 5000 iterations AdaGrad-FD ends below line search: benchmarks/bench_optimisers.py.)"""
    runs, table = table3["runs"], table3["table"]
    f0 = {m: r["loss_history_m"][0] for m, r in runs.items()}
    assert np.ptp(list(f0.values())) < 1e-9 * max(f0.values())
    h_ls = np.asarray(runs["line-search"]["loss_history_m"])
    assert np.all(np.diff(h_ls) <= 1e-9 * h_ls[0])
    assert table["line-search"][-1] <= table["gd"][-1] * (1 + 1e-6)
    assert table["adagrad-fd"][-1] < table["gd"][-1] and table["adagrad"][-1] < table["gd"][-1]
    K = runs["adagrad-fd"]["iterations"]
    for m in ("adagrad-fd", "adagrad"):
        x = np.asarray(runs[m]["x"])
        assert np.all(np.abs(x) <= 2 * 0.005 * np.sqrt(K) + 1e-12), m
    print({m: np.round(v, 3).tolist() for m, v in table.items()})


def test_levenberg_marquardt_reaches_adagrad_fd_within_10_iterations(table3):
    reach = table3["reach"]["levenberg-marquardt"]
    print("target", table3["target_m"], "LM", reach)
    assert reach["reached"] and reach["iterations"] <= 10


def test_table3_resumes_from_the_methods_it_finished(table3, noisy):
    """A study given the runs of the methods an earlier call finished runs only the rest (here
    Levenberg-Marquardt) and reports the same table and the same iterations to the target."""
    data, cfg, _ = noisy
    ran = []
    done = {m: r for m, r in table3["runs"].items() if m != "levenberg-marquardt"}
    again = table3_study(data, cfg, max_steps=20, ls_max_steps=10,
                         reach_methods=("levenberg-marquardt",), done=done,
                         on_run=lambda m, r: ran.append(m))
    assert ran == ["levenberg-marquardt"]
    assert again["table"] == table3["table"]
    assert again["target_m"] == table3["target_m"]
    assert ({m: v["iterations"] for m, v in again["reach"].items()}
            == {m: v["iterations"] for m, v in table3["reach"].items()})


@pytest.fixture(scope="module")
def noise_free_direct():
    err = ImuErrorModel(gyro_bias_deg_per_h=tuple(TRUE_X[:3]), accel_bias_ug=tuple(TRUE_X[3:]))
    cal, nav = simulate_paper(0, errors=err, rate_hz=10.0, static1_s=141.0, rotation_s=18.0,
                              static2_s=141.0, navigation_duration_s=1200.0)
    return build_loss_data(cal, nav, init="truth", kf_rate_hz=2.0, nav_rate_hz=2.0, direct=True)


@pytest.mark.parametrize("method", ["gauss-newton", "levenberg-marquardt"])
def test_noise_free_direct_least_squares(noise_free_direct, method):
    """Noise off, biases only, direct F: from hundreds of metres to below 1e-3 m in <= 5
    iterations with Gauss-Newton (Levenberg-Marquardt's damping costs it a few more: <= 10), the
    observable biases recovered, and the vertical accelerometer bias (which a static
    horizontal-position loss cannot see) kept bounded and reported as uninformed."""
    data, cfg = noise_free_direct
    res = minimise_loss(data, cfg, method, max_steps=30)
    h = res.loss_history_m
    print(method, h[:8], res.x, res.termination)
    assert h[0] > 100.0
    k = int(np.nonzero(h < 1e-3)[0][0])
    assert k <= (5 if method == "gauss-newton" else 10)
    np.testing.assert_allclose(res.x[[0, 1, 3, 4]], TRUE_X[[0, 1, 3, 4]], rtol=1e-3)
    assert abs(res.x[5]) < 1.0  # stays at its start (0), not 1e7 micro-g
    jac = res.extra["jacobian"]
    assert jac["rank"] < 6
    weakest = np.abs(np.asarray(jac["uninformed_directions"][-1]))
    assert np.argmax(weakest) == 5  # the uninformed direction is nab_z


def test_through_the_kf_conditioning_is_reported(noisy):
    data, cfg, _ = noisy
    res = minimise_loss(data, cfg, "levenberg-marquardt", max_steps=3)
    jac = res.extra["jacobian"]
    s = np.asarray(jac["singular_values"])
    assert s.shape == (6,) and np.all(np.diff(s) <= 0)
    assert jac["condition_number"] > 1e3  # F through the KF hardly depends on what the KF observes
    assert len(jac["informed_directions"]) == jac["rank"]


class Cliff(eqx.Module):
    """A loss that is finite near 0 and NaN beyond |y_0| > 0.3."""

    @property
    def size(self):
        return 6

    def loss(self, y):
        return jnp.where(jnp.abs(y[0]) > 0.3, jnp.nan, jnp.sum((y - 1.0) ** 2))


@pytest.mark.parametrize("method", ["adagrad-fd", "adagrad", "gd", "line-search"])
def test_non_finite_loss_stops_with_best_iterate(method):
    from kfjax.optimise import make_solver

    solver = make_solver(method, **({"eta": 0.2} if "adagrad" in method else
                                    {"step_size": 0.2} if method == "gd" else {"alpha0": 0.2}))
    res = run_solver(solver, Cliff(), jnp.zeros(6), method=method, max_steps=200)
    assert np.isfinite(res.loss_m)
    assert abs(res.y[0]) <= 0.3
    assert res.loss_m == pytest.approx(np.min(res.loss_history_m))
    if method != "line-search":  # the line search rejects the NaN trials and goes on
        assert "non-finite" in res.termination


def test_non_finite_gauss_newton_through_the_kf_stops_cleanly(noisy):
    """An undamped Gauss-Newton step through the KF diverges: the solver stops
    and returns its best finite iterate."""
    data, cfg, _ = noisy
    res = minimise_loss(data, cfg, "gauss-newton", max_steps=20)
    assert np.isfinite(res.loss_m) and np.all(np.isfinite(res.y))
    assert res.loss_m <= res.loss_history_m[0] + 1e-12


def test_bad_options():
    q = Quadratic(a=jnp.ones(6), c=jnp.zeros(6))
    with pytest.raises(ConfigError):
        run_solver(AdaGradFD(), q, jnp.zeros(6), method="adagrad-fd", max_steps=0)
    with pytest.raises(ConfigError):
        AdaGradFD(fd="parallel")
    from kfjax.optimise import make_solver

    with pytest.raises(ConfigError):
        make_solver("newton")
    with pytest.raises(ConfigError):
        make_solver("gd", learning_rate=1.0)


def test_in_sample_loss_matches_F(noisy):
    """The reported loss is F at the estimate (no stale value)."""
    data, cfg, _ = noisy
    for m in ("line-search", "levenberg-marquardt"):
        res = minimise_loss(data, cfg, m, max_steps=3)
        assert res.loss_m == pytest.approx(float(loss_jit(jnp.asarray(res.y), data, cfg)),
                                           rel=1e-9)
