"""Offscreen filmstrip frames (EGL)."""

import numpy as np

from pglab.gait.evaluate import EvalConfig
from pglab.gait.gait import START_THETA
from pglab.gait.render import filmstrip


def test_filmstrip_frames_are_rgb_and_show_motion():
    frames = filmstrip(
        START_THETA, n_frames=3, config=EvalConfig.noiseless(duration=1.5, settle=0.5, ramp=0.25), width=160, height=120
    )
    assert frames.shape == (3, 120, 160, 3) and frames.dtype == np.uint8
    assert frames.std() > 10  # not a blank image
    assert np.abs(frames[0].astype(int) - frames[1].astype(int)).sum() > 0  # legs moved
