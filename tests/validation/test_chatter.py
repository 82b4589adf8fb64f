"""Chattering measures of muscle activity (viz/chatter.py)."""

import numpy as np
import pytest

from iid_pin.viz.chatter import chatter_table, profile_chatter


def test_smooth_unimodal_profile_has_ratio_one_and_no_alternations():
    t = np.linspace(0.0, 1.0, 101)
    r = 0.1 + 0.8 * np.sin(np.pi * t) ** 2
    c = profile_chatter("vasti", r)
    assert c.ratio == pytest.approx(1.0, abs=1e-12)
    assert c.alternations == 0


def test_point_to_point_flipping_is_counted_and_raises_the_ratio():
    r = np.array([0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 1.0])       # up-down-up three times over
    c = profile_chatter("deltoid", r)
    assert c.alternations == 3
    assert c.total_variation == pytest.approx(5.0)
    assert c.smooth_variation == pytest.approx(1.0)          # a single rise from 0 to 1
    assert c.ratio == pytest.approx(5.0)


def test_small_wiggles_under_the_threshold_are_not_alternations():
    r = 0.5 + 0.005 * (-1.0) ** np.arange(20)
    assert profile_chatter("soleus", r, threshold=0.02).alternations == 0
    assert profile_chatter("soleus", r, threshold=0.001).alternations == 17


def test_constant_profile_has_undefined_ratio_and_table_lists_every_muscle():
    c = profile_chatter("tib_ant", np.zeros(10))
    assert np.isnan(c.ratio) and c.alternations == 0
    table = chatter_table([c, profile_chatter("vasti", np.array([0.0, 1.0, 0.0]))])
    assert "| tib_ant |" in table and "| vasti | 2.00 | 2.00 | 1.00 | 0 |" in table
