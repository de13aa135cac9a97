"""Bradley-Terry Elo: hand-computed MLEs, recovery of known ratings within the fit's own standard
errors, finiteness for unbeaten players, anchoring and bootstrap intervals."""

import numpy as np
import pytest

from pglab.go.play.elo import ELO_PER_NAT, bootstrap_elo, expected_score, fit_elo


def test_two_players_three_to_one_is_400_log10_3():
    # MLE of σ(d) = 3/4 is d = ln 3: 400 log10(3) = 190.85 Elo (the ridge is negligible here).
    games = [(0, 1, 1.0)] * 3 + [(0, 1, 0.0)]
    elo = fit_elo(games, 2, anchor=1, anchor_rating=1000.0, ridge=1e-9)
    assert elo[1] == 1000.0
    assert elo[0] - elo[1] == pytest.approx(400 * np.log10(3), abs=1e-4)
    assert expected_score(elo[0], elo[1]) == pytest.approx(0.75, abs=1e-6)


def test_draws_count_half_and_colour_order_does_not_matter():
    a = fit_elo([(0, 1, 0.5)] * 4 + [(0, 1, 1.0)], 2, ridge=1e-9)
    b = fit_elo([(1, 0, 0.5)] * 4 + [(1, 0, 0.0)], 2, ridge=1e-9)
    np.testing.assert_allclose(a, b, atol=1e-6)
    assert a[0] - a[1] == pytest.approx(ELO_PER_NAT * np.log(3 / 2), abs=1e-4)  # score 3 of 5 = 0.6


def test_unbeaten_player_gets_a_finite_rating_above_the_others():
    games = [(0, 1, 1.0)] * 5 + [(1, 2, 1.0)] * 3 + [(1, 2, 0.0)] * 2
    elo = fit_elo(games, 3, anchor=2, anchor_rating=0.0, ridge=1e-3)
    assert np.all(np.isfinite(elo)) and elo[0] > elo[1] > elo[2] == 0.0


def test_recovers_known_ratings_within_its_standard_errors():
    rng = np.random.default_rng(0)
    true = np.array([0.0, 150.0, -200.0, 400.0, 50.0])
    games = []
    for _ in range(3000):
        i, j = rng.choice(5, size=2, replace=False)
        games.append((i, j, float(rng.random() < expected_score(true[i], true[j]))))
    elo = fit_elo(games, 5, anchor=0, anchor_rating=0.0, ridge=1e-6)
    # Standard errors of the differences to the anchor from the Fisher information at the truth.
    theta = true / ELO_PER_NAT
    info = np.zeros((5, 5))
    for i, j, _ in games:
        p = 1 / (1 + np.exp(-(theta[i] - theta[j])))
        w = p * (1 - p)
        info[i, i] += w
        info[j, j] += w
        info[i, j] -= w
        info[j, i] -= w
    cov = np.linalg.inv(info[1:, 1:])  # the anchor's rating is fixed
    se = np.sqrt(np.diag(cov)) * ELO_PER_NAT
    assert np.all(np.abs(elo[1:] - true[1:]) < 4 * se), (elo, true, se)


def test_bootstrap_intervals_contain_the_point_and_shrink_with_more_games():
    rng = np.random.default_rng(1)

    def games(n):
        return [(0, 1, float(rng.random() < 0.7)) for _ in range(n)] + [
            (1, 2, float(rng.random() < 0.6)) for _ in range(n)
        ]

    small = bootstrap_elo(games(20), 3, anchor=2, n_boot=300, seed=0)
    large = bootstrap_elo(games(320), 3, anchor=2, n_boot=300, seed=0)
    for fit in (small, large):
        assert np.all(fit["lo"] <= fit["elo"] + 1e-9) and np.all(fit["elo"] <= fit["hi"] + 1e-9)
        assert fit["lo"][2] == fit["hi"][2] == 0.0  # the anchor is a point by construction
    # Widths scale like 1/sqrt(games): 16x the games, about 1/4 of the width (loosely: 1/2).
    assert (large["hi"][0] - large["lo"][0]) < 0.5 * (small["hi"][0] - small["lo"][0])


def test_bad_games_are_rejected():
    with pytest.raises(ValueError, match="two different"):
        fit_elo([(0, 0, 1.0)], 2)
    with pytest.raises(ValueError, match="score"):
        fit_elo([(0, 1, 2.0)], 2)
    with pytest.raises(ValueError, match="ridge"):
        fit_elo([(0, 1, 1.0)], 2, ridge=0.0)
