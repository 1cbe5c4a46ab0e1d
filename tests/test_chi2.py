"""navlab.estimation.chi2 against scipy.stats (the independent reference)."""

import numpy as np
import pytest
from scipy import stats

from navlab.estimation.chi2 import chi2_cdf, chi2_ppf, chi2_sf, norm_ppf


@pytest.mark.parametrize("df", [1, 2, 3, 6, 9, 30, 300])
def test_chi2_matches_scipy_stats(df):
    p = np.array([1e-6, 0.025, 0.5, 0.95, 0.9999])
    np.testing.assert_allclose(chi2_ppf(p, df), stats.chi2.ppf(p, df), rtol=1e-12)
    for q in p:
        assert chi2_ppf(float(q), df) == pytest.approx(stats.chi2.ppf(q, df), rel=1e-12)
    x = np.array([0.1, 1.0, 5.0, 40.0])
    np.testing.assert_allclose(chi2_cdf(x, df), stats.chi2.cdf(x, df), rtol=1e-12)
    np.testing.assert_allclose(chi2_sf(x, df), stats.chi2.sf(x, df), rtol=1e-10)


def test_norm_ppf_matches_scipy_stats():
    p = np.array([1e-9, 0.025, 0.5, 0.975])
    np.testing.assert_allclose(norm_ppf(p), stats.norm.ppf(p), rtol=1e-13)
