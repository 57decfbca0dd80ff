"""InfoNCE (Eq. 3) and SIGReg (Eq. 17-18) against independent float64 computations; the direct
cross-correlation estimator of L_dis against a shared code."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

import sys
from pathlib import Path

from dill_cli.losses import cross_correlation, dis_loss, info_nce, sigreg, view_offset

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from ldis_sensitivity import estimates  # noqa: E402 - the shared-code batches, one definition


@pytest.fixture(autouse=True, scope="module")
def _one_thread():
    # Small tensors on a shared 2-core machine: one thread avoids OpenMP contention.
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def _gen(seed: int) -> torch.Generator:
    return torch.Generator().manual_seed(seed)


def _unit_dirs(m: int, d: int, seed: int) -> np.ndarray:
    r = np.random.default_rng(seed).normal(size=(m, d))
    return r / np.linalg.norm(r, axis=1, keepdims=True)


def _ep_closed_form(s: np.ndarray, sigma: float) -> float:
    """Paper Eq. 17, term by term, in float64."""
    b = len(s)
    d = s[:, None] - s[None, :]
    first = np.exp(-(d**2) / (2 * sigma**2)).sum() / b**2
    second = 2 * sigma / (b * math.sqrt(sigma**2 + 1)) * np.exp(-(s**2) / (2 * (sigma**2 + 1))).sum()
    third = sigma / math.sqrt(sigma**2 + 2)
    return first - second + third


def _sigreg_closed_form(u: np.ndarray, dirs: np.ndarray, sigma: float) -> float:
    """Paper Eq. 18: the mean of Eq. 17 over the directions."""
    return float(np.mean([_ep_closed_form(u @ r, sigma) for r in dirs]))


# ----------------------------------------------------------------------------- SIGReg


@pytest.mark.parametrize("sigma", [0.25, 0.5, 1.0, 2.0])
@pytest.mark.parametrize("scale,shift", [(1.0, 0.0), (0.3, 0.0), (2.0, 0.5), (1.0, 2.0)])
def test_sigreg_matches_eq17_closed_form(sigma: float, scale: float, shift: float) -> None:
    rng = np.random.default_rng(0)
    u = rng.normal(size=(200, 6)) * scale + shift
    dirs = _unit_dirs(16, 6, 1)
    expected = _sigreg_closed_form(u, dirs, sigma)
    got64 = sigreg(torch.from_numpy(u), sigma=sigma, directions=torch.from_numpy(dirs)).item()
    got32 = sigreg(torch.from_numpy(u).float(), sigma=sigma, directions=torch.from_numpy(dirs).float()).item()
    assert got64 == pytest.approx(expected, rel=1e-5, abs=1e-9)
    assert got32 == pytest.approx(expected, rel=1e-4, abs=1e-7)


def test_eq17_is_the_weighted_cf_distance_scipy_quad() -> None:
    """Eq. 17's closed form equals int |phi_B(t) - e^{-t^2/2}|^2 w(t) dt with w the
    N(0, 1/sigma^2) density, the integral sigreg's quadrature evaluates."""
    integrate = pytest.importorskip("scipy.integrate")
    rng = np.random.default_rng(3)
    for sigma, s in [(1.0, rng.normal(size=40)), (0.7, 1.5 * rng.normal(size=25) + 0.4), (2.0, rng.normal(size=30))]:

        def integrand(t: float) -> float:
            re = np.cos(t * s).mean() - math.exp(-t * t / 2)
            im = np.sin(t * s).mean()
            w = sigma / math.sqrt(2 * math.pi) * math.exp(-(sigma * t) ** 2 / 2)
            return (re * re + im * im) * w

        quad, _ = integrate.quad(integrand, -np.inf, np.inf, limit=400, epsabs=1e-12, epsrel=1e-10)
        closed = _ep_closed_form(s, sigma)
        assert quad == pytest.approx(closed, rel=1e-6)
        # one direction in 1-D: the projection is the sample itself
        ours = sigreg(torch.from_numpy(s)[:, None], sigma=sigma, directions=torch.ones(1, 1, dtype=torch.float64))
        assert ours.item() == pytest.approx(quad, rel=1e-5)


def test_sigreg_gaussian_shrinks_with_batch() -> None:
    g = _gen(0)
    small = np.mean([sigreg(torch.randn(64, 16, generator=g), 128, generator=_gen(i)).item() for i in range(4)])
    large = np.mean([sigreg(torch.randn(1024, 16, generator=g), 128, generator=_gen(i)).item() for i in range(4)])
    assert 0 < large < small / 6  # ~1/B: 16x in expectation
    assert large < 2e-3


def test_sigreg_penalises_non_gaussian_batches() -> None:
    g = _gen(1)
    x = torch.randn(512, 8, generator=g)
    base = sigreg(x, 256, generator=_gen(5)).item()
    mix = torch.randn(8, 8, generator=g)
    cases = {
        "shift": x + 1.0,
        "scale_up": 2.0 * x,
        "scale_down": 0.5 * x,
        "correlated": x @ (torch.eye(8) + 0.8 * mix / mix.norm() * 8**0.5),
    }
    for name, u in cases.items():
        assert sigreg(u, 256, generator=_gen(5)).item() > 5 * base, name
    # same mean and variance, other shape (1-D, where no projection averages it away)
    one = torch.ones(1, 1)
    gauss = sigreg(torch.randn(2048, 1, generator=g), directions=one).item()
    uniform = sigreg((torch.rand(2048, 1, generator=g) - 0.5) * 12**0.5, directions=one).item()
    assert uniform > 3 * gauss


def test_sigreg_penalises_cross_covariance_of_concatenated_halves() -> None:
    """u = cat([z_task, z_dom]): each half N(0, I) either way; only the dependence differs."""
    g = _gen(2)
    a = torch.randn(512, 4, generator=g)
    b = torch.randn(512, 4, generator=g)
    indep = sigreg(torch.cat([a, b], dim=1), 512, generator=_gen(7)).item()
    same = sigreg(torch.cat([a, a], dim=1), 512, generator=_gen(7)).item()
    partly = sigreg(torch.cat([a, (a + b) / 2**0.5], dim=1), 512, generator=_gen(7)).item()
    assert same > 8 * indep
    assert indep < partly < same


def test_sigreg_gradients_flow_and_are_finite() -> None:
    for scale in (1.0, 1e-3, 30.0):
        u = (scale * torch.randn(64, 10, generator=_gen(3))).requires_grad_()
        loss = sigreg(u, 64, generator=_gen(4))
        loss.backward()
        assert torch.isfinite(loss) and torch.isfinite(u.grad).all()
        assert u.grad.abs().sum() > 0


@pytest.mark.slow
def test_sigreg_descent_moves_batch_toward_standard_normal() -> None:
    # (Moderate start: EP's gradient vanishes on samples many sigma from all others.)
    u = (1.8 * torch.randn(128, 4, generator=_gen(6)) + 1.0).requires_grad_()
    opt = torch.optim.Adam([u], lr=0.1)
    g = _gen(8)
    start = sigreg(u, 64, generator=_gen(9)).item()
    for _ in range(60):
        opt.zero_grad()
        sigreg(u, 32, generator=g).backward()  # fresh directions every step
        opt.step()
    end = sigreg(u, 64, generator=_gen(9)).item()
    assert end < start / 10
    assert u.detach().mean().abs() < 0.2 and abs(u.detach().std().item() - 1.0) < 0.2


def test_sigreg_directions_and_generators() -> None:
    u = torch.randn(32, 5, generator=_gen(0))
    assert sigreg(u, 16, generator=_gen(1)) == sigreg(u, 16, generator=_gen(1))
    assert sigreg(u, 16, generator=_gen(1)) != sigreg(u, 16, generator=_gen(2))
    # drawn directions = normalised Gaussians from the generator
    r = torch.randn(16, 5, generator=_gen(1))
    r = r / r.norm(dim=1, keepdim=True)
    assert torch.allclose(sigreg(u, 16, generator=_gen(1)), sigreg(u, directions=r), rtol=1e-6)
    torch.manual_seed(11)
    a = sigreg(u, 16)
    torch.manual_seed(11)
    assert sigreg(u, 16) == a  # default RNG when no generator
    half = sigreg(u.half(), directions=r)  # low precision input is computed in float32
    assert half.dtype == torch.float32 and torch.isfinite(half)


def test_sigreg_rejects_bad_input() -> None:
    with pytest.raises(ValueError):
        sigreg(torch.randn(1, 4))
    with pytest.raises(ValueError):
        sigreg(torch.randn(8, 4), directions=torch.randn(3, 5))
    with pytest.raises(ValueError):
        sigreg(torch.randn(8, 4), sigma=0.0)


# ----------------------------------------------------------------------------- InfoNCE


def test_info_nce_hand_computed() -> None:
    z = torch.tensor([[1.0, 0.0], [0.0, 2.0]])
    z_pos = torch.tensor([[1.0, 1.0], [0.0, 1.0]])
    tau = 0.5
    # cosine similarities: row 0 -> (1/sqrt2, 0), row 1 -> (1/sqrt2, 1)
    c = 1 / math.sqrt(2)
    l0 = -math.log(math.exp(c / tau) / (math.exp(c / tau) + math.exp(0.0)))
    l1 = -math.log(math.exp(1 / tau) / (math.exp(c / tau) + math.exp(1 / tau)))
    assert info_nce(z, z_pos, tau).item() == pytest.approx((l0 + l1) / 2, rel=1e-6)
    # one direction only: swapping anchors and positives changes the value here
    assert info_nce(z_pos, z, tau).item() != pytest.approx((l0 + l1) / 2, rel=1e-3)


def test_info_nce_alignment_low_shuffle_high() -> None:
    z = torch.randn(16, 128, generator=_gen(0))
    aligned = info_nce(z, 3.0 * z, 0.1).item()  # cosine: scale-free
    perm = torch.roll(torch.arange(16), 1)  # a derangement
    shuffled = info_nce(z, z[perm], 0.1).item()
    assert aligned < 0.05
    assert shuffled > 5.0
    # at a very high temperature every candidate is equally likely: log B
    assert info_nce(z, z, 1e4).item() == pytest.approx(math.log(16), rel=1e-3)


def test_info_nce_gradients() -> None:
    z = torch.randn(8, 4, generator=_gen(1), requires_grad=True)
    p = torch.randn(8, 4, generator=_gen(2), requires_grad=True)
    info_nce(z, p, 0.2).backward()
    assert z.grad.abs().sum() > 0 and p.grad.abs().sum() > 0
    assert torch.isfinite(z.grad).all() and torch.isfinite(p.grad).all()


def test_info_nce_rejects_bad_input() -> None:
    with pytest.raises(ValueError):
        info_nce(torch.randn(4, 3), torch.randn(5, 3), 0.1)
    with pytest.raises(ValueError):
        info_nce(torch.randn(4, 3), torch.randn(4, 3), 0.0)


def test_cross_correlation_hand_computed() -> None:
    a = torch.tensor([[1.0, 0.0], [-1.0, 1.0], [1.0, 0.0], [-1.0, -1.0]])
    b = torch.tensor([[2.0], [-2.0], [2.0], [-2.0]])  # = 2 * a[:, 0]; independent of a[:, 1]
    assert cross_correlation(a, b).item() == pytest.approx(0.5, abs=1e-4)  # entries 1 and 0
    assert cross_correlation(a, -3 * b).item() == pytest.approx(0.5, abs=1e-4)  # scale- and sign-free
    with pytest.raises(ValueError, match="two"):
        cross_correlation(a, b[:3])


def test_a_shared_code_moves_cross_correlation_much_more_than_sigreg() -> None:
    """A view bit spread over both halves: SIGReg moves, the direct estimator moves far more (in
    units of its batch-to-batch spread); a code in z_curr alone is no dependence, and only the
    direct estimator says so (SIGReg reads it as non-Gaussianity)."""
    base, shared, alone = (estimates(case, 10) for case in ("independent", "shared", "curr_only"))

    def z(got, name):
        return (got[name].mean() - base[name].mean()) / base[name].std()

    assert z(shared, "cross_correlation") > 10 * z(shared, "sigreg") > 0
    assert shared["cross_correlation"].mean() > 5 * base["cross_correlation"].mean()
    assert abs(z(alone, "cross_correlation")) < 3
    assert alone["sigreg"].mean() > 1.5 * base["sigreg"].mean()


def test_cross_correlation_descent_removes_the_dependence_not_the_scale() -> None:
    g = torch.Generator().manual_seed(0)
    b = torch.randn(64, 8, generator=g)
    a = (0.5 * torch.randn(64, 8, generator=g) + b[:, :1]).requires_grad_(True)
    opt = torch.optim.SGD([a], lr=20.0)
    start = cross_correlation(a, b).item()
    for _ in range(200):
        opt.zero_grad()
        cross_correlation(a, b).backward()
        opt.step()
    assert cross_correlation(a, b).item() < 0.2 * start
    assert a.detach().std(0).min().item() > 0.3  # standardised inside: shrinking a cannot help


def test_dis_loss_is_the_chosen_estimator_of_the_two_halves() -> None:
    """The encoder and the policies turn ``dis_estimator`` into L_dis through one function: SIGReg of the
    joint [a; b] (same directions from the same generator) or the halves' cross-correlation."""
    torch.manual_seed(0)
    a, b = torch.randn(64, 8), torch.randn(64, 6)
    g1, g2 = torch.Generator().manual_seed(3), torch.Generator().manual_seed(3)
    want = sigreg(torch.cat([a, b], 1), num_directions=32, sigma=0.5, generator=g1)
    got = dis_loss(a, b, "sigreg", num_directions=32, sigma=0.5, generator=g2)
    assert torch.equal(got, want)
    assert torch.equal(dis_loss(a, b, "cross_correlation"), cross_correlation(a, b))
    with pytest.raises(ValueError, match="unknown L_dis estimator 'hsic'"):
        dis_loss(a, b, "hsic")


def test_grouped_info_nce_is_eq3_for_distinct_groups_and_spares_a_code_of_the_group():
    # beyond the paper (pretrain_encoder.task_positives): with one group per pair it is Eq. 3 exactly;
    # a latent that codes only the group (4 groups of 4 pairs, one orthogonal vector each) costs Eq. 3
    # at least log 4 (it cannot tell a group's pairs apart) and the grouped loss almost nothing
    g = torch.Generator().manual_seed(0)
    z, zp = torch.randn(16, 8, generator=g), torch.randn(16, 8, generator=g)
    torch.testing.assert_close(info_nce(z, zp, 0.1, torch.arange(16)), info_nce(z, zp, 0.1))
    groups = torch.arange(16) // 4
    code = torch.eye(8)[groups]
    assert info_nce(code, code, 0.1) > math.log(4) - 1e-3
    assert info_nce(code, code, 0.1, groups) < 1e-3
    with pytest.raises(ValueError, match="groups"):
        info_nce(z, zp, 0.1, torch.arange(8))


def test_view_offset_sees_a_camera_shift_shared_by_every_task_and_not_the_task_itself():
    # beyond the paper (pretrain_encoder.l_view): 6 tasks x 4 cameras; a latent that is its task's
    # code alone scores ~1/B, one whose every task the camera moves along one direction scores far more,
    # the task code (not centred away, whatever its size) adds nothing, and unknown cameras (-1) are left out
    g = torch.Generator().manual_seed(0)
    task, cam = torch.arange(6).repeat_interleave(16), torch.arange(4).repeat(24)
    code = 3.0 * torch.randn(6, 32, generator=g)
    noise = 0.3 * torch.randn(96, 32, generator=g)
    clean = code[task] + noise
    shifted = clean + torch.outer((cam - 1.5) / 1.5, torch.randn(32, generator=g))
    free, moved = view_offset(clean, task, cam), view_offset(shifted, task, cam)
    assert free < 0.05 and moved > 5 * free
    assert torch.isclose(view_offset(clean + 10 * code[task], task, cam), free, rtol=1e-3)
    hidden = torch.where(torch.arange(96) % 2 == 0, cam, -1)
    assert torch.isclose(view_offset(shifted, task, hidden), view_offset(shifted[::2], task[::2], cam[::2]))
    z = shifted.clone().requires_grad_(True)
    view_offset(z, task, cam).backward()
    assert torch.isfinite(z.grad).all() and z.grad.abs().sum() > 0
