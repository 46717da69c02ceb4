#!/usr/bin/env python3
"""Write the SciPy/NumPy/Matplotlib reference fixtures for the `study` crate's `stats` module.

Writes `study/fixtures/stats/scipy.json` with deterministic cases (fixed numpy seed):

* `wilcoxon`: paired samples and what
  `scipy.stats.wilcoxon(x, y, zero_method='wilcox', correction=False, alternative='two-sided',
  method='auto')` returns for them (statistic, p-value), plus the method 'auto' picked (decided
  by the same rule as scipy/stats/_wilcoxon.py, and checked by re-running SciPy with that method
  where SciPy allows it), the z statistic of the normal approximation (from method='asymptotic'),
  W+ and W- from `scipy.stats.rankdata`, and for the exact methods the p-value as an exact
  fraction counted here by brute force / integer dynamic programming;
* `holm`: p-value vectors and their Holm adjustment, computed by hand below (Holm 1979);
* `descriptive`: arrays with `np.mean`, `np.std(ddof=1)`, `np.median` and `np.quantile` (default
  'linear' method) at several levels, and `matplotlib.cbook.boxplot_stats` (whis=1.5).

Paired samples with ties or zeros are built from multiples of 1/4 so that `x - y` is exact in
binary floating point and ties are real ties.

Usage (from anywhere; paths are relative to this script):

    target/venv/bin/python tools/make_stats_fixtures.py [--out DIR]

`--out` defaults to `../study/fixtures/stats` relative to this script (the `study` crate's fixtures).
"""

from __future__ import annotations

import argparse
import json
import platform
import warnings
from fractions import Fraction
from pathlib import Path

import matplotlib
import numpy as np
import scipy
from matplotlib import cbook
from scipy import stats

SEED = 20240918
QUANTILE_LEVELS = [0.0, 0.1, 0.25, 1 / 3, 0.5, 0.6, 0.75, 0.9, 0.99, 1.0]


def auto_method(d: np.ndarray) -> str:
    """The method scipy 1.17's wilcoxon(method='auto') uses (scipy/stats/_wilcoxon.py)."""
    n = d.size
    if n > 50:
        return "normal"
    nonzero = np.abs(d[d != 0])
    has_ties = np.unique(nonzero).size != nonzero.size
    n_zero = int(np.count_nonzero(d == 0))
    if not (has_ties or n_zero > 0):
        return "exact"
    if n <= 13:
        return "exact_conditional"  # stats.PermutationMethod(): all 2**n sign flips
    return "normal"


def exact_two_sided_p(d: np.ndarray) -> Fraction:
    """min(1, 2 min(P(W+ <= w), P(W+ >= w))) under random signs of the (average) ranks, exactly."""
    nz = d[d != 0]
    ranks = stats.rankdata(np.abs(nz))  # average ranks
    r2 = [int(round(2 * r)) for r in ranks]
    assert all(abs(2 * r - v) == 0 for r, v in zip(ranks, r2))
    observed = sum(v for v, di in zip(r2, nz) if di > 0)
    counts = {0: 1}
    for r in r2:
        nxt = dict(counts)
        for s, c in counts.items():
            nxt[s + r] = nxt.get(s + r, 0) + c
        counts = nxt
    total = 2 ** len(r2)
    le = sum(c for s, c in counts.items() if s <= observed)
    ge = sum(c for s, c in counts.items() if s >= observed)
    return min(Fraction(1), Fraction(2 * min(le, ge), total))


def wilcoxon_case(name: str, x: np.ndarray, y: np.ndarray) -> dict:
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    d = x - y
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = stats.wilcoxon(x, y, zero_method="wilcox", correction=False,
                             alternative="two-sided", method="auto")
        asym = stats.wilcoxon(x, y, zero_method="wilcox", correction=False,
                              alternative="two-sided", method="asymptotic")
    method = auto_method(d)
    nz = d[d != 0]
    ranks = stats.rankdata(np.abs(nz))
    w_plus = float(ranks[nz > 0].sum())
    w_minus = float(ranks[nz < 0].sum())
    assert float(res.statistic) == min(w_plus, w_minus), name
    rec = {
        "name": name,
        "x": [float(v) for v in x],
        "y": [float(v) for v in y],
        "n_pairs": int(d.size),
        "n": int(nz.size),
        "zeros": int(d.size - nz.size),
        "method": method,
        "statistic": float(res.statistic),
        "p_value": float(res.pvalue),
        "w_plus": w_plus,
        "w_minus": w_minus,
        "rank_biserial": (w_plus - w_minus) / (w_plus + w_minus),
    }
    if method == "normal":
        # The auto p-value is the asymptotic one; SciPy reports z as -|z| for two-sided tests.
        assert float(asym.pvalue) == float(res.pvalue), name
        rec["z_abs"] = abs(float(asym.zstatistic))
    else:
        p = exact_two_sided_p(d)
        # SciPy's exact and enumerated p-values are sums of dyadic rationals, exact in binary.
        assert float(p) == float(res.pvalue), (name, p, res.pvalue)
        rec["p_exact_numerator"] = p.numerator
        rec["p_exact_denominator"] = p.denominator
        if method == "exact":
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                ex = stats.wilcoxon(x, y, zero_method="wilcox", correction=False,
                                    alternative="two-sided", method="exact")
            assert float(ex.pvalue) == float(res.pvalue), name
    return rec


def quarters(rng: np.random.Generator, n: int, lo: int, hi: int) -> np.ndarray:
    """n multiples of 1/4 in [lo/4, hi/4): exact differences, frequent ties."""
    return rng.integers(lo, hi, size=n) / 4.0


def wilcoxon_cases(rng: np.random.Generator) -> list[dict]:
    cases = []
    # Exact: no ties, no zeros.
    x = rng.normal(10, 2, 5)
    cases.append(wilcoxon_case("n5_exact", x, x - rng.normal(0.5, 1, 5)))
    x = rng.normal(0, 1, 6)
    cases.append(wilcoxon_case("n6_exact_all_positive", x + np.arange(1, 7) * 0.37, x))
    x = rng.normal(0, 1, 8)
    cases.append(wilcoxon_case("n8_exact", x, rng.normal(0.2, 1, 8)))
    # The project's usual design: 4 shapes x 3 trials.
    x = rng.gamma(2.0, 0.05, 12)
    cases.append(wilcoxon_case("n12_exact", x, x * rng.uniform(0.7, 1.2, 12)))
    cases.append(wilcoxon_case("n12_exact_null", rng.normal(0, 1, 12), rng.normal(0, 1, 12)))
    # Ties and zeros, small n: exact conditional (SciPy's enumerating permutation test).
    a = quarters(rng, 12, 0, 12)
    cases.append(wilcoxon_case("n12_ties", a, a - quarters(rng, 12, -3, 6)))
    a = quarters(rng, 12, 0, 40)
    b = a - rng.normal(0.4, 0.5, 12)
    b[[2, 7]] = a[[2, 7]]
    cases.append(wilcoxon_case("n12_zeros", a, b))
    a = quarters(rng, 13, 0, 12)
    cases.append(wilcoxon_case("n13_ties_zeros", a, a - quarters(rng, 13, -2, 3)))
    cases.append(wilcoxon_case("n10_all_tied_magnitude", np.full(10, 1.0),
                               np.array([0.5, 1.5, 0.5, 0.5, 1.5, 0.5, 0.5, 0.5, 1.5, 0.5])))
    cases.append(wilcoxon_case("n7_one_nonzero", np.arange(7.0), np.array([0, 1, 2, 3, 4, 5, 7.0])))
    # Ties or zeros, n > 13: normal approximation with tie correction.
    a = quarters(rng, 14, 0, 20)
    cases.append(wilcoxon_case("n14_ties_normal", a, a - quarters(rng, 14, -3, 8)))
    a = quarters(rng, 30, 0, 40)
    cases.append(wilcoxon_case("n30_ties_zeros_normal", a, a - quarters(rng, 30, -4, 6)))
    a = quarters(rng, 24, 0, 40)
    cases.append(wilcoxon_case("n24_zeros_normal", a, a - np.where(np.arange(24) % 5 == 0, 0.0,
                                                                    rng.normal(0.3, 1.0, 24))))
    # Larger exact cases and the n = 50 / 51 boundary.
    x = rng.normal(0, 1, 20)
    cases.append(wilcoxon_case("n20_exact", x, x - rng.normal(0.3, 1, 20)))
    x = rng.normal(0, 1, 30)
    cases.append(wilcoxon_case("n30_exact", x, x - rng.normal(0.25, 1, 30)))
    x = rng.normal(0, 1, 50)
    cases.append(wilcoxon_case("n50_exact_boundary", x, x - rng.normal(0.2, 1, 50)))
    x = rng.normal(0, 1, 51)
    cases.append(wilcoxon_case("n51_normal_boundary", x, x - rng.normal(0.2, 1, 51)))
    a = quarters(rng, 80, 0, 60)
    cases.append(wilcoxon_case("n80_ties_normal_small_p", a, a - quarters(rng, 80, -2, 9)))
    return cases


def holm_by_hand(p: list[float]) -> list[float]:
    """Holm (1979) step-down adjustment: min(1, max_{j<=i} (m - j + 1) p_(j)), input order."""
    p = np.asarray(p, dtype=np.float64)
    m = p.size
    order = np.argsort(p, kind="stable")
    adj_sorted = np.minimum(1.0, np.maximum.accumulate((m - np.arange(m)) * p[order]))
    out = np.empty(m)
    out[order] = adj_sorted
    return [float(v) for v in out]


def holm_cases(rng: np.random.Generator) -> list[dict]:
    vectors = [
        [0.01, 0.04, 0.03, 0.005],
        [0.2, 0.01, 0.01, 0.04, 0.3, 0.5],  # ties
        [0.04, 0.5, 0.02, 0.03],  # monotonicity enforced
        [0.6, 0.9, 0.7],  # all capped at 1
        [0.012],
        [0.0, 1.0, 0.05, 1e-12],
        [float(v) for v in rng.uniform(0, 0.1, 12)],
        [float(v) for v in rng.beta(0.3, 2.0, 24)],
    ]
    return [{"p": v, "adjusted": holm_by_hand(v)} for v in vectors]


def descriptive_cases(rng: np.random.Generator) -> list[dict]:
    arrays = {
        "normal_12": rng.normal(0.05, 0.02, 12),
        "with_outliers_15": np.concatenate([rng.normal(1.0, 0.1, 13), [2.5, -0.8]]),
        "duplicates_9": np.array([3.0, 1.0, 2.0, 2.0, 2.0, 5.0, 1.0, 3.0, 2.0]),
        "single": np.array([0.125]),
        "two": np.array([-1.5, 4.25]),
        "negative_7": -rng.exponential(3.0, 7),
        "offset_1e9_10": 1e9 + rng.normal(0, 1, 10),
        "skewed_40": rng.lognormal(0.0, 1.2, 40),
        "integers_20": rng.integers(-5, 6, 20).astype(np.float64),
        "whisker_at_quartile_4": np.array([0.0, 10.0, 10.0, 10.0]),
    }
    out = []
    for name, a in arrays.items():
        a = np.asarray(a, dtype=np.float64)
        (bs,) = cbook.boxplot_stats(a, whis=1.5)
        rec = {
            "name": name,
            "x": [float(v) for v in a],
            "mean": float(np.mean(a)),
            "median": float(np.median(a)),
            "quantile_levels": QUANTILE_LEVELS,
            "quantiles": [float(v) for v in np.quantile(a, QUANTILE_LEVELS)],
            "box": {
                "q1": float(bs["q1"]),
                "median": float(bs["med"]),
                "q3": float(bs["q3"]),
                "whisker_low": float(bs["whislo"]),
                "whisker_high": float(bs["whishi"]),
                "outliers": sorted(float(v) for v in bs["fliers"]),
                "min": float(np.min(a)),
                "max": float(np.max(a)),
            },
        }
        if a.size >= 2:
            rec["std_dev"] = float(np.std(a, ddof=1))
        out.append(rec)
    return out


def main() -> None:
    here = Path(__file__).resolve().parent
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=here.parent / "study" / "fixtures" / "stats",
                        help="output directory (default: ../study/fixtures/stats relative to this script)")
    args = parser.parse_args()
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)

    rng = np.random.default_rng(SEED)
    doc = {
        "generator": "tools/make_stats_fixtures.py",
        "seed": SEED,
        "scipy_version": scipy.__version__,
        "numpy_version": np.__version__,
        "matplotlib_version": matplotlib.__version__,
        "python_version": platform.python_version(),
        "wilcoxon_call": "scipy.stats.wilcoxon(x, y, zero_method='wilcox', correction=False, "
                         "alternative='two-sided', method='auto')",
        "wilcoxon": wilcoxon_cases(rng),
        "holm": holm_cases(rng),
        "descriptive": descriptive_cases(rng),
    }
    path = out / "scipy.json"
    with open(path, "w", encoding="utf-8") as f:
        json.dump(doc, f, indent=1, allow_nan=False)
        f.write("\n")
    methods = [c["method"] for c in doc["wilcoxon"]]
    print(f"wrote {path}: {len(methods)} Wilcoxon cases "
          f"({', '.join(f'{m}: {methods.count(m)}' for m in sorted(set(methods)))}), "
          f"{len(doc['holm'])} Holm vectors, {len(doc['descriptive'])} arrays")


if __name__ == "__main__":
    main()
