"""The losses of DILL: InfoNCE (paper Eq. 3) and SIGReg (Appendix A.2, Eq. 17-18), and one
direct dependence estimator beyond the paper (``cross_correlation``) offered beside SIGReg for
L_dis.

``info_nce`` trains the task and domain encoders (and aligns the policy's lookahead latent);
``sigreg`` is the Gaussian disentanglement regulariser applied to a concatenation of two
latents, ``u = cat([z_a, z_b], dim=1)``: matching the joint latent to N(0, I) drives the
cross-covariance of the two halves to zero (Appendix A.2, "Why Gaussian matching encourages
disentanglement").

SIGReg, as computed here
------------------------
For each unit direction r_m the batch is projected, s_i = r_m^T u_i, and compared with
N(0, 1) through the Epps-Pulley statistic of Eq. 17, whose closed form is

    EP_sigma(s) = 1/B^2 sum_ij exp(-(s_i - s_j)^2 / (2 sigma^2))
                  - 2 sigma / (B sqrt(sigma^2 + 1)) sum_i exp(-s_i^2 / (2 (sigma^2 + 1)))
                  + sigma / sqrt(sigma^2 + 2).

That closed form is exactly the weighted L2 distance between characteristic functions

    EP_sigma(s) = int_R |phi_B(t) - exp(-t^2 / 2)|^2  w_sigma(t) dt,
    phi_B(t)    = 1/B sum_i exp(i t s_i)                (empirical CF),
    w_sigma(t)  = sigma / sqrt(2 pi) * exp(-sigma^2 t^2 / 2)   (the N(0, 1/sigma^2) density),

so sigma is the paper's bandwidth in sample space; the weight's width in t is 1/sigma (for
the default sigma = 1 the weight is the standard normal density). We evaluate the integral
by quadrature rather than the O(B^2) double sum, because it costs O(B K) per direction and
stays non-negative in float32 (a sum of squares, no cancellation of O(1) terms):

* the integrand is even in t (|phi_B(-t) - g|^2 = |conj(phi_B(t)) - g|^2), so we integrate
  over [0, t_max] and double it;
* composite trapezoid rule on K equally spaced knots on [0, t_max], t_max = 6 / sigma (six
  standard deviations of the weight: the integrand is <= 4 and the weight's mass beyond
  t_max is 2e-9, so truncation costs < 1e-8 absolute); K = 41 for sigma >= 1, and
  1 + ceil(40 / sigma) for sigma < 1, so that the spacing h <= 0.15 also resolves the
  N(0, 1) CF exp(-t^2/2) when the weight is wide.

The trapezoid rule is spectrally accurate here (a Gaussian-weighted trigonometric
integrand): for projections of standard deviation up to ~4 max(sigma, 1) it matches
Eq. 17 to ~1e-8 relative in float64 (tested against the closed form and
scipy.integrate.quad); it aliases (pairs 2 pi / h >= 42 max(sigma, 1) apart look close)
only for projections far outside the N(0, 1) range the loss drives them to. (As for any Epps-Pulley loss with a
Gaussian weight, the gradient on a sample many sigma away from the others vanishes.)
Eq. 18 then averages EP over the M directions. There is no factor B (the paper's form):
for N(0, I) samples the statistic tends to 0 like 1/B.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import Tensor

from dill_cli.names import DIS_ESTIMATORS

__all__ = ["cross_correlation", "dis_loss", "info_nce", "sigreg"]

_KNOTS_PER_UNIT_SIGMA = 40  # intervals on [0, t_max] for sigma >= 1 (41 knots)
_T_MAX_STD = 6.0  # t_max in units of the weight's standard deviation 1 / sigma
_NORM_EPS = 1e-8  # guards the L2 normalisation of all-zero latents


def info_nce(z: Tensor, z_pos: Tensor, tau: float, groups: Tensor | None = None) -> Tensor:
    """InfoNCE of paper Eq. 3 with in-batch negatives, anchors -> positives.

    ``-1/B sum_i log( exp(sim(z_i, z+_i)/tau) / sum_k exp(sim(z_i, z+_k)/tau) )`` with
    ``sim`` the cosine similarity. Only one direction is used (the paper's sum runs over
    the positives ``z+_k``), so it is not the symmetric CLIP loss.

    ``groups`` (beyond the paper) makes it multi-positive: every ``z+_k`` of anchor i's group
    is a positive, ``-log( sum_{k: g_k = g_i} exp(s_ik) / sum_k exp(s_ik) )`` (the "sum inside the
    log" form of supervised contrastive learning), so rows of one group (one episode, one task)
    are no longer pushed apart. Distinct groups (or ``None``) give Eq. 3 exactly.

    Args:
        z: anchors, shape (B, D).
        z_pos: positives, shape (B, D); row i is the positive of ``z[i]``, the other rows
            are its negatives.
        tau: temperature, > 0.
        groups: optional integer labels, shape (B,), of the pairs.

    Returns:
        The mean loss over the batch, a scalar tensor.
    """
    if z.ndim != 2 or z.shape != z_pos.shape:
        raise ValueError(f"info_nce expects two (B, D) tensors of one shape, got {tuple(z.shape)} and {tuple(z_pos.shape)}")
    if not tau > 0:
        raise ValueError(f"info_nce temperature must be > 0, got {tau}")
    z_n = F.normalize(z, dim=1, eps=_NORM_EPS)
    p_n = F.normalize(z_pos, dim=1, eps=_NORM_EPS)
    logits = (z_n @ p_n.T / tau).float()
    if groups is None:
        targets = torch.arange(z.shape[0], device=z.device)
        # cross_entropy applies a stable log-softmax over each row: exactly Eq. 3's ratio.
        return F.cross_entropy(logits, targets)
    if groups.shape != (z.shape[0],):
        raise ValueError(f"info_nce groups must have shape ({z.shape[0]},), got {tuple(groups.shape)}")
    g = groups.to(z.device)
    same = g[:, None] == g[None, :]  # the diagonal is always a positive
    positives = logits.masked_fill(~same, float("-inf"))
    return (torch.logsumexp(logits, 1) - torch.logsumexp(positives, 1)).mean()


def _random_directions(m: int, d: int, generator: torch.Generator | None) -> Tensor:
    """M directions uniform on S^{D-1}: normalised standard Gaussians (float32, on the
    generator's device so that a seeded generator gives the same draw everywhere)."""
    device = generator.device if generator is not None else torch.device("cpu")
    g = torch.randn(m, d, generator=generator, device=device, dtype=torch.float32)
    return g / g.norm(dim=1, keepdim=True).clamp_min(_NORM_EPS)


def _quadrature(sigma: float, device: torch.device, dtype: torch.dtype) -> tuple[Tensor, Tensor]:
    """Knots t_k on [0, 6/sigma] and weights such that sum_k c_k f(t_k) approximates
    int_R f(t) w_sigma(t) dt for an even f (trapezoid rule, doubled for t < 0)."""
    intervals = math.ceil(_KNOTS_PER_UNIT_SIGMA * max(1.0, 1.0 / sigma) - 1e-9)
    t = torch.linspace(0.0, _T_MAX_STD / sigma, intervals + 1, dtype=torch.float64)
    h = float(t[1] - t[0])
    trap = torch.full_like(t, h)
    trap[0] = trap[-1] = h / 2
    density = sigma / math.sqrt(2 * math.pi) * torch.exp(-0.5 * (sigma * t) ** 2)
    c = 2.0 * trap * density
    return t.to(device=device, dtype=dtype), c.to(device=device, dtype=dtype)


def sigreg(
    u: Tensor,
    num_directions: int = 256,
    sigma: float = 1.0,
    directions: Tensor | None = None,
    generator: torch.Generator | None = None,
) -> Tensor:
    """SIGReg: Epps-Pulley statistic (Eq. 17) of random 1-D projections, averaged (Eq. 18).

    Args:
        u: a batch of latents, shape (B, D) with B >= 2; for the disentanglement loss
            ``u = torch.cat([z_task, z_dom], dim=1)``.
        num_directions: M, the number of random directions drawn when ``directions`` is None.
        sigma: the Gaussian kernel bandwidth of Eq. 17 (> 0).
        directions: optional (M, D) tensor of unit vectors (used as given, not
            renormalised); overrides ``num_directions`` and ``generator``.
        generator: the torch.Generator the directions are drawn from (None: torch's
            default RNG). Pass a seeded generator and call every step to resample.

    Returns:
        A scalar tensor, differentiable w.r.t. ``u``; >= 0, and ~0 when the projections
        look N(0, 1). Computed in float32 (or float64 if ``u`` is float64).
    """
    if u.ndim != 2 or u.shape[0] < 2:
        raise ValueError(f"sigreg expects a (B, D) batch with B >= 2, got shape {tuple(u.shape)}")
    if not sigma > 0:
        raise ValueError(f"sigreg sigma must be > 0, got {sigma}")
    # Half precision cannot resolve the 1/B-sized statistic: compute in float32 at least.
    dtype = torch.float64 if u.dtype == torch.float64 else torch.float32
    x = u.to(dtype)
    if directions is None:
        if num_directions < 1:
            raise ValueError(f"sigreg num_directions must be >= 1, got {num_directions}")
        directions = _random_directions(num_directions, x.shape[1], generator)
    elif directions.ndim != 2 or directions.shape[1] != x.shape[1]:
        raise ValueError(
            f"sigreg directions must be (M, {x.shape[1]}), got shape {tuple(directions.shape)}"
        )
    r = directions.to(device=x.device, dtype=dtype)

    s = x @ r.T  # (B, M) projections
    t, c = _quadrature(sigma, x.device, dtype)
    arg = s.unsqueeze(-1) * t  # (B, M, K)
    re = torch.cos(arg).mean(dim=0)  # Re phi_B(t), (M, K)
    im = torch.sin(arg).mean(dim=0)  # Im phi_B(t); the N(0, 1) CF is real
    err = (re - torch.exp(-0.5 * t * t)) ** 2 + im**2
    ep = err @ c  # (M,) Epps-Pulley statistic per direction
    return ep.mean()


def cross_correlation(a: Tensor, b: Tensor, eps: float = 1e-5) -> Tensor:
    """Mean squared entry of the batch cross-correlation matrix of ``a`` (B, Da) and ``b`` (B, Db).

    Beyond the paper: SIGReg asks the joint ``[a; b]`` to look N(0, I) along random directions,
    and a code shared by a few dimensions of both halves moves a random projection very little
    (tests/test_losses.py measures it), so it hardly penalises the dependence that L_dis is
    meant to remove. This measures the dependence directly: each column is standardised over
    the batch (so the loss cannot fall by shrinking ``a``), ``C = a_s^T b_s / B`` and the result
    is ``mean(C ** 2)`` in [0, 1] — the linear-kernel HSIC of the standardised halves, scaled.
    For independent halves it is ~1/B (sampling noise); a shared code raises it towards the
    code's share of the dimensions. Differentiable; float32 at least.
    """
    if a.ndim != 2 or b.ndim != 2 or a.shape[0] != b.shape[0] or a.shape[0] < 2:
        raise ValueError(f"cross_correlation expects two (B, D) batches with one B >= 2, got "
                         f"{tuple(a.shape)} and {tuple(b.shape)}")
    dtype = torch.float64 if torch.float64 in (a.dtype, b.dtype) else torch.float32
    a, b = a.to(dtype), b.to(dtype)
    a = (a - a.mean(0)) / (a.std(0, unbiased=False) + eps)
    b = (b - b.mean(0)) / (b.std(0, unbiased=False) + eps)
    c = a.T @ b / a.shape[0]
    return (c * c).mean()


def view_offset(z: Tensor, groups: Tensor, cameras: Tensor) -> Tensor:
    """How far the camera moves the latents ``z`` (B, D) of one group, beyond the paper.

    Each row is centred on the batch mean of its group (``groups`` (B,), e.g. the task), so what is
    left is where a clip sits within its task; the result is the :func:`cross_correlation` of those
    residuals with the indicators of the row's camera (``cameras`` (B,), -1: unknown, left out). A
    latent whose every task is shifted by the camera along one direction scores high; one in which
    the camera says nothing beyond the task scores ~1/B. Differentiable in ``z``.
    """
    keep = cameras >= 0
    z, groups, cameras = z[keep], groups[keep], cameras[keep]
    if len(z) < 2:
        return z.sum() * 0.0
    _, g = torch.unique(groups, return_inverse=True)
    _, c = torch.unique(cameras, return_inverse=True)
    count = torch.zeros(int(g.max()) + 1, device=z.device, dtype=z.dtype).index_add_(0, g, torch.ones_like(g, dtype=z.dtype))
    mean = torch.zeros(len(count), z.shape[1], device=z.device, dtype=z.dtype).index_add_(0, g, z) / count[:, None]
    indicators = torch.nn.functional.one_hot(c).to(z.dtype)
    return cross_correlation(z - mean[g], indicators)


def dis_loss(a: Tensor, b: Tensor, estimator: str = "sigreg", *, num_directions: int = 256, sigma: float = 1.0,
             generator: torch.Generator | None = None) -> Tensor:
    """L_dis between two latents of the same clips, ``a`` (B, Da) and ``b`` (B, Db): the one place that
    turns the ``dis_estimator`` setting into a loss, for the encoder and for the policies alike.

    ``sigreg`` (the paper's) asks the joint ``[a; b]`` to look N(0, I) along ``num_directions`` random
    directions; ``cross_correlation`` (beyond the paper) is the batch cross-correlation of the halves.
    Callers pass ``b`` detached where the paper stops its gradient.
    """
    if estimator == "cross_correlation":
        return cross_correlation(a, b)
    if estimator == "sigreg":
        return sigreg(torch.cat([a, b.to(a.dtype)], dim=1), num_directions=num_directions, sigma=sigma,
                      generator=generator)
    raise ValueError(f"unknown L_dis estimator {estimator!r}; choose one of {', '.join(DIS_ESTIMATORS)}")
