"""Table 4.2's default noise reading (issue 16, item 1): white noise on η, uniform on
±A_noise with A_noise = A_signal/√SNR (eq. 4.10), against its closed-form moments."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mpctrack import find_formulation, load_formulation
from mpctrack.dynamics.camera import relative_geometry
from mpctrack.problem import registry
from mpctrack.problem.schema import PlannerSpec
from mpctrack.sim.loop import _streams, make_planners


@pytest.mark.parametrize("noise", ["uniform", "gaussian"])
def test_noise_amplitude_by_reading(noise: str) -> None:
    form = load_formulation(find_formulation("ch4-static"))
    a_sig, snr = math.radians(30), 4.0
    a_noise = a_sig / math.sqrt(snr)
    opts = registry.planners()["spiral"].options(snr=snr, noise_signal_deg=30.0, noise=noise)
    (planner, _), = make_planners(form, PlannerSpec("spiral", "spiral", opts), _streams(0, 1))
    state = np.array([-50.0, 0.0, 0.2, 0.0])
    true_eta = float(relative_geometry(state, 80.0, np.zeros(2))[0])
    errs = np.array([planner._measure(state, np.zeros(2))[0] - true_eta
                     for _ in range(20000)])
    if noise == "uniform":  # peak A_noise: |n| ≤ A_noise, E|n| = A_noise/2, var A²/3
        assert np.abs(errs).max() <= a_noise + 1e-12
        assert np.abs(errs).max() > 0.99 * a_noise
        assert np.abs(errs).mean() == pytest.approx(a_noise / 2, rel=0.03)
        assert errs.var() == pytest.approx(a_noise ** 2 / 3, rel=0.05)
    else:  # mean |n| = A_noise
        assert np.abs(errs).mean() == pytest.approx(a_noise, rel=0.03)
        assert np.abs(errs).max() > 2 * a_noise


def test_table_42_variants_use_the_uniform_reading() -> None:
    form = load_formulation(find_formulation("ch4-noise-50"))
    kinds = {name: spec.options.noise for name, spec in form.planners.items()
             if spec.options.snr is not None}
    assert kinds and all(v == ("gaussian" if k.startswith("gauss-") else "uniform")
                         for k, v in kinds.items())
