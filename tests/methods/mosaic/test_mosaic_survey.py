"""The shared tiny survey cuts its frames at the planted positions, deterministically."""

import numpy as np

from support.surveys import FRAME, make_survey


def test_frames_are_cut_at_the_planted_positions():
    survey = make_survey(noise=0.0)
    frame = survey.session.frames[7].image.astype(float)
    x, y = survey.tops[7].astype(int)
    truth = survey.texture[y:y + FRAME[0], x:x + FRAME[1]].astype(float)
    assert np.corrcoef(frame.ravel(), truth.ravel())[0, 1] > 0.999
    assert np.abs(survey.tops - np.rint(survey.tops)).max() == 0


def test_survey_is_deterministic_and_errors_are_planted():
    a, b = make_survey(seed=4), make_survey(seed=4)
    np.testing.assert_array_equal(a.tops, b.tops)
    np.testing.assert_array_equal(a.session.frames[3].image, b.session.frames[3].image)
    nominal = np.array([[c * 224.0, s * 112.0] for c in range(3) for s in range(5)])
    errors = a.tops - a.tops[0] - nominal
    assert np.abs(errors).max() <= 6 and np.abs(errors).max() > 0
