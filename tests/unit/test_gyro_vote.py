"""Mid-value selection and fault isolation of the three gyro channels."""

import numpy as np
import pytest
from conftest import deg

from sahrs.errors import InputError
from sahrs.monitor import GyroVoteSettings, vote_gyros

RATE = 30.0


def _channels(rng, n_s=120.0, bias_deg_s=1.0, sf=0.01, noise_deg_s=0.1, fast=False):
    """Three honest channels: own bias (~1 deg/s), scale factor (~1 %), noise."""
    t = np.arange(int(n_s * RATE)) / RATE
    amp = 150 * deg if fast else 20 * deg
    true = np.column_stack([amp * np.sin(0.7 * t), 0.3 * amp * np.cos(0.4 * t), 0.1 * amp * np.sin(0.2 * t)])
    ch = np.empty((t.size, 3, 3))
    for c in range(3):
        scale = 1 + sf * rng.standard_normal(3)
        ch[:, c] = true * scale + bias_deg_s * deg * rng.standard_normal(3) + noise_deg_s * deg * rng.standard_normal((t.size, 3))
    return t, true, ch


def test_mid_value_of_three_is_the_median(rng):
    # channels without bias: the learnt offsets stay at noise level, the vote is the median
    t, _, ch = _channels(rng, n_s=20, bias_deg_s=0.0, sf=0.0)
    v = vote_gyros(ch, time_s=t)
    k = t > 5.0  # after the initial acquisition of the channel offsets
    np.testing.assert_allclose(v.rate_b[k], np.median(ch, axis=1)[k], atol=0.05 * deg)
    assert (v.n_used == 3).all() and (v.excluded == -1).all() and v.events == ()


def test_one_wild_channel_is_never_selected(rng):
    t, true, ch = _channels(rng, n_s=20, bias_deg_s=0.0, sf=0.0)
    wild = rng.integers(0, 3, t.size)
    ch[np.arange(t.size), wild] += rng.choice([-1, 1], (t.size, 1)) * 50 * deg  # every frame one channel off
    v = vote_gyros(ch, GyroVoteSettings(persist_s=1e9), time_s=t)
    assert np.abs(v.rate_b - true).max() < 0.5 * deg


@pytest.mark.parametrize("fast", [False, True])
def test_no_false_isolation_with_honest_channels(fast):
    for seed in range(10):
        t, _, ch = _channels(np.random.default_rng(seed), fast=fast)
        v = vote_gyros(ch, time_s=t)
        assert v.events == (), (seed, v.events)


@pytest.mark.parametrize("channel", [0, 1, 2])
@pytest.mark.parametrize("axis", [0, 2])
def test_hardover_isolated_within_persistence(rng, channel, axis):
    t, true, ch = _channels(rng, fast=True)
    ch[t >= 60.0, channel, axis] += 20 * deg
    s = GyroVoteSettings()
    v = vote_gyros(ch, s, time_s=t)
    assert len(v.events) == 1 and v.events[0].kind == "excluded" and v.events[0].channel == channel
    latency = v.events[0].time_s - 60.0
    assert 0 < latency <= s.persist_s + 2 / RATE
    # mid-value selection kept the voted rate healthy before and after isolation
    assert np.max(np.abs(v.rate_b - true)) < 6 * deg
    assert (v.excluded[t >= v.events[0].time_s] == channel).all()
    assert (v.excluded[t < v.events[0].time_s] == -1).all()
    assert (v.n_used[t > v.events[0].time_s] == 2).all()


def test_drifting_and_noisy_channels_isolated(rng):
    t, true, ch = _channels(rng)
    drift = ch.copy()
    drift[t >= 50, 0, 1] += 1.0 * deg * (t[t >= 50] - 50)  # 1 deg/s per s
    v = vote_gyros(drift, time_s=t)
    assert v.events[0].channel == 0
    # isolated within 1 s of the drift exceeding the bound (which it does after a few s)
    exceed = t[(t >= 50) & (v.deviation_b[:, 0] > v.bound)][0]
    assert v.events[0].time_s - exceed < 1.0
    noisy = ch.copy()
    noisy[t >= 50, 2] += 5 * deg * rng.standard_normal((int((t >= 50).sum()), 3))
    v = vote_gyros(noisy, time_s=t)
    assert v.events[0].channel == 2 and v.events[0].time_s - 50 < 1.0


def test_two_channel_disagreement_flagged(rng):
    t, true, ch = _channels(rng)
    ch[t >= 30, 0, 0] += 20 * deg
    ch[t >= 60, 1, 1] -= 20 * deg  # second failure: cannot be isolated any more
    v = vote_gyros(ch, time_s=t)
    kinds = [e.kind for e in v.events]
    assert kinds == ["excluded", "dual_disagreement"]
    assert v.dual_disagree[t > 61].all() and not v.dual_disagree[t < 60].any()
    # two-channel operation follows the remaining channels (their average up to a constant)
    k = np.flatnonzero((t > 40) & (t < 59))
    d = v.rate_b[k] - ch[k][:, 1:].mean(axis=1)
    assert np.ptp(d, axis=0).max() < 1e-12


def test_exclusion_is_bumpless(rng):
    """After an exclusion the voted rate keeps the mid-value's bias (no step to chase)."""
    t, true, ch = _channels(rng, bias_deg_s=0.0)
    ch[:, 0] += 1.5 * deg
    ch[:, 2] -= 2.0 * deg  # mid-value: channel 1 (no bias); plain average of 1, 2: -1 deg/s
    ch[t >= 60, 0, 1] += 20 * deg
    v = vote_gyros(ch, time_s=t)
    assert v.events[0].channel == 0
    before = (t > 50) & (t < 59.9)
    after = (t > 61) & (t < 120)
    bias_before = (v.rate_b[before] - true[before]).mean(axis=0)
    bias_after = (v.rate_b[after] - true[after]).mean(axis=0)
    assert np.abs(bias_after - bias_before).max() < 0.1 * deg
    plain = ch[after][:, 1:].mean(axis=1) - true[after]
    assert np.abs(plain.mean(axis=0) - bias_before).max() > 0.9 * deg


def test_missing_samples_use_the_others(rng):
    t, true, ch = _channels(rng, n_s=20)
    ch[300:310, 1] = np.nan
    v = vote_gyros(ch, time_s=t)
    assert (v.n_used[300:310] == 2).all()
    assert np.isfinite(v.rate_b).all()
    # no step in the voted bias while one channel is missing
    err = v.rate_b - true
    assert np.abs(err[300:310].mean(axis=0) - err[280:300].mean(axis=0)).max() < 0.15 * deg
    assert v.events == ()


def test_inputs_not_modified_and_bad_shapes(rng):
    t, _, ch = _channels(rng, n_s=2)
    before = ch.copy()
    vote_gyros(ch, time_s=t)
    assert np.array_equal(before, ch)
    with pytest.raises(InputError, match="shape"):
        vote_gyros(ch[:, :, :2])
    with pytest.raises(InputError, match="increasing"):
        vote_gyros(ch, time_s=t[::-1])
    with pytest.raises(InputError, match="persist_s"):
        GyroVoteSettings(persist_s=0)
