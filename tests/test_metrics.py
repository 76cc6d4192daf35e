import numpy as np
import pytest

from parce_bench.metrics import auroc, compare_groups, confusion_matrix, fpr_at_tpr, ks_distance

pytestmark = pytest.mark.unit


def test_perfect_separation():
    competent, less = np.array([0.9, 0.8, 0.95]), np.array([0.1, 0.2])
    result = compare_groups(competent, less)
    assert result == {"ks": 1.0, "auroc": 1.0, "fpr95": 0.0, "n": [3, 2]}


def test_hand_computed_auroc_and_ks():
    # outlier score = -competency; positives = less competent group
    competent = np.array([0.9, 0.6, 0.4])
    less = np.array([0.5, 0.1])
    # pairs (pos, neg) ranked correctly: 0.5<0.9, 0.5<0.6, 0.5>0.4 (wrong), 0.1 < all -> 5/6
    assert auroc(competent, less) == pytest.approx(5 / 6)
    # ECDFs: max gap at x in [0.1, 0.4): F_less=0.5, F_comp=0 -> 0.5 ; at x in [0.5,0.6): 1 - 1/3
    assert ks_distance(competent, less) == pytest.approx(2 / 3)


def test_fpr_at_tpr_hand_computed():
    competent = np.array([0.9, 0.8, 0.3, 0.2])
    less = np.array([0.25, 0.1])
    # catching both positives needs threshold at 0.25 -> flags competent 0.2 only: FPR 1/4
    assert fpr_at_tpr(competent, less) == pytest.approx(0.25)
    # TPR 0.5 needs only 0.1 -> no competent score below 0.1
    assert fpr_at_tpr(competent, less, tpr=0.5) == pytest.approx(0.0)


def test_ties_count_half():
    assert auroc(np.array([0.5, 0.7]), np.array([0.5])) == pytest.approx(0.75)


def test_all_equal_scores_are_chance():
    result = compare_groups(np.full(10, 0.3), np.full(7, 0.3))
    assert result["auroc"] == pytest.approx(0.5)
    assert result["ks"] == pytest.approx(0.0)
    assert result["fpr95"] == pytest.approx(1.0)


def test_reversed_scores():
    assert auroc(np.array([0.1, 0.2]), np.array([0.8, 0.9])) == pytest.approx(0.0)


def test_empty_group_is_a_clear_error():
    with pytest.raises(ValueError, match="less competent group is empty"):
        compare_groups(np.array([0.1]), np.array([]))
    with pytest.raises(ValueError, match="competent group is empty"):
        auroc(np.array([]), np.array([0.2]))


def test_nan_scores_rejected():
    with pytest.raises(ValueError, match="NaN"):
        ks_distance(np.array([np.nan, 0.2]), np.array([0.1]))


def test_bad_tpr():
    with pytest.raises(ValueError, match="tpr"):
        fpr_at_tpr(np.array([0.1]), np.array([0.2]), tpr=1.5)


def _fpr_at_tpr_by_counting(competent, less, tpr=0.95):
    """An independent FPR@TPR: flag every score at or below each threshold, count."""
    competent, less = np.asarray(competent, float), np.asarray(less, float)
    best = 1.0
    for threshold in np.unique(np.concatenate([competent, less])):
        if np.mean(less <= threshold) >= tpr:
            best = min(best, float(np.mean(competent <= threshold)))
    return best


@pytest.mark.parametrize(
    "competent, less",
    [
        (np.arange(20) / 20, np.arange(20) / 20),  # identical groups: FPR@95 is 0.95, not 1
        (np.repeat([0.2, 0.5, 0.9], [5, 10, 5]), np.repeat([0.1, 0.2, 0.5], [2, 17, 1])),
        (np.round(np.random.default_rng(0).random(200), 1), np.random.default_rng(1).random(60)),
        (
            np.round(np.random.default_rng(2).random(300), 2),
            np.round(np.random.default_rng(3).random(300) * 0.8, 2),
        ),
    ],
)
def test_fpr_at_tpr_on_tied_scores_matches_counting(competent, less):
    expected = _fpr_at_tpr_by_counting(competent, less)
    assert fpr_at_tpr(competent, less) == pytest.approx(expected)


def test_fpr_at_tpr_of_identical_groups():
    scores = np.arange(20) / 20
    assert fpr_at_tpr(scores, scores) == pytest.approx(0.95)


def test_confusion_matrix_counts_true_rows_against_predicted_columns():
    labels = np.array([0, 0, 1, 2, 2, 2])
    predicted = np.array([0, 1, 1, 2, 0, 2])
    assert confusion_matrix(labels, predicted, 3).tolist() == [[1, 1, 0], [0, 1, 0], [1, 0, 2]]
    assert confusion_matrix(labels, predicted, 4).shape == (4, 4)  # a class without images
    with pytest.raises(ValueError, match=r"in \[0, 3\)"):
        confusion_matrix(np.array([0, 3]), np.array([0, 0]), 3)
    with pytest.raises(ValueError, match="differ"):
        confusion_matrix(labels, predicted[:2], 3)
