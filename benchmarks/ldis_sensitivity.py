"""How much each L_dis estimator moves when z_curr and z_dom share a code (issue: "L_dis that can see
a shared code"). Prints, per case, each estimator's mean and spread over seeded batches.

Cases, at the policy's sizes (B = 64, d_z = 128 per half):
* independent: both halves N(0, I);
* shared: one binary code (a view bit, say) spread over every dimension of both halves through
  fixed random loadings, ``share`` of each dimension's variance, the rest N(0, I);
* curr_only: the same code in z_curr alone (no dependence between the halves, only non-Gaussianity);
* dims: the code itself written into the first dimension of both halves (the rest N(0, I)).

    python benchmarks/ldis_sensitivity.py [--batches 30] [--share 0.5]
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from dill_cli.losses import cross_correlation, sigreg

CASES = ("independent", "shared", "curr_only", "dims")


def code_batch(case: str, seed: int, batch: int = 64, dim: int = 128, share: float = 0.5,
               rank: int = 1) -> tuple[torch.Tensor, torch.Tensor]:
    """``(z_curr, z_dom)`` of one seeded batch of ``case`` (the module docstring)."""
    if case not in CASES:
        raise ValueError(f"unknown case {case!r} (known: {', '.join(CASES)})")
    g = torch.Generator().manual_seed(seed)
    a, b = torch.randn(batch, dim, generator=g), torch.randn(batch, dim, generator=g)
    code = torch.randint(0, 2, (batch, rank), generator=g).float() * 2 - 1
    loadings = torch.Generator().manual_seed(123)  # the same code directions in every batch
    la = torch.randn(rank, dim, generator=loadings) / rank ** 0.5
    lb = torch.randn(rank, dim, generator=loadings) / rank ** 0.5
    if case in ("shared", "curr_only"):
        a = (1 - share) ** 0.5 * a + share ** 0.5 * code @ la
    if case == "shared":
        b = (1 - share) ** 0.5 * b + share ** 0.5 * code @ lb
    if case == "dims":
        a[:, :rank], b[:, :rank] = code, code
    return a, b


def estimates(case: str, batches: int, share: float = 0.5) -> dict[str, np.ndarray]:
    """Each estimator's value on ``batches`` seeded batches of ``case``."""
    out: dict[str, list[float]] = {"sigreg": [], "cross_correlation": []}
    for s in range(batches):
        a, b = code_batch(case, s, share=share)
        out["sigreg"].append(sigreg(torch.cat([a, b], 1), 64, generator=torch.Generator().manual_seed(s)).item())
        out["cross_correlation"].append(cross_correlation(a, b).item())
    return {k: np.asarray(v) for k, v in out.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batches", type=int, default=30)
    ap.add_argument("--share", type=float, default=0.5)
    args = ap.parse_args()
    torch.set_num_threads(1)
    base = estimates("independent", args.batches, args.share)
    print(f"{'case':12s} {'estimator':18s} {'mean':>9s} {'std':>9s} {'x indep.':>9s} {'z vs indep.':>11s}")
    for case in CASES:
        got = base if case == "independent" else estimates(case, args.batches, args.share)
        for name, v in got.items():
            z = (v.mean() - base[name].mean()) / base[name].std()
            print(f"{case:12s} {name:18s} {v.mean():9.5f} {v.std():9.5f} {v.mean() / base[name].mean():9.2f} {z:11.1f}")


if __name__ == "__main__":
    main()
