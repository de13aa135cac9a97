"""Offscreen filmstrips of a gait (numpy RGB frames), rendered with EGL.

The GL context is MuJoCo's EGL one (`mujoco.egl`, what MUJOCO_GL=egl
selects), created directly, so frames render headless whether or not
MUJOCO_GL was set before mujoco was imported (osmesa and glfw do not work
on these machines).
"""

from __future__ import annotations

import io

import mujoco
import numpy as np

from pglab.gait.evaluate import EvalConfig, Evaluator


def render_qpos(
    model: mujoco.MjModel, qpos: np.ndarray, width: int = 320, height: int = 240, camera: str = "side"
) -> np.ndarray:
    """Render one frame per row of qpos [k, nq] -> uint8 RGB [k, height, width, 3]."""
    from mujoco.egl import GLContext

    qpos = np.atleast_2d(np.asarray(qpos, dtype=float))
    if qpos.shape[1] != model.nq:
        raise ValueError(f"qpos must have {model.nq} columns, got {qpos.shape[1]}")
    if width > model.vis.global_.offwidth or height > model.vis.global_.offheight:
        raise ValueError(
            f"frame {width}x{height} exceeds the offscreen buffer "
            f"{model.vis.global_.offwidth}x{model.vis.global_.offheight}"
        )
    cam_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
    if cam_id < 0:
        raise ValueError(f"model has no camera {camera!r}")
    ctx = GLContext(width, height)
    ctx.make_current()
    try:
        data = mujoco.MjData(model)
        scene = mujoco.MjvScene(model, maxgeom=1000)
        option, cam = mujoco.MjvOption(), mujoco.MjvCamera()
        cam.type, cam.fixedcamid = mujoco.mjtCamera.mjCAMERA_FIXED, cam_id
        context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150.value)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, context)
        rect = mujoco.MjrRect(0, 0, width, height)
        frames = np.empty((qpos.shape[0], height, width, 3), dtype=np.uint8)
        for k, q in enumerate(qpos):
            data.qpos[:] = q
            mujoco.mj_forward(model, data)
            mujoco.mjv_updateScene(model, data, option, None, cam, mujoco.mjtCatBit.mjCAT_ALL.value, scene)
            mujoco.mjr_render(rect, scene, context)
            mujoco.mjr_readPixels(frames[k], None, rect, context)
        context.free()
    finally:
        ctx.free()
    return frames[:, ::-1].copy()


def filmstrip(
    theta,
    n_frames: int = 8,
    seed: int = 0,
    config: EvalConfig | None = None,
    width: int = 320,
    height: int = 240,
    start: float | None = None,
    span: float | None = None,
) -> np.ndarray:
    """Frames of one traversal of theta, evenly spaced over the timed walk.

    Args:
        theta: [12] gait parameters.
        n_frames: number of frames.
        seed: traversal noise seed (use `EvalConfig.noiseless()` for a clean take).
        start, span: time window (s) of the frames; default: the timed walk,
            one gait cycle long.
    Returns:
        uint8 RGB frames [n_frames, height, width, 3].
    """
    if n_frames < 1:
        raise ValueError(f"n_frames must be >= 1, got {n_frames}")
    theta = np.asarray(theta, dtype=float).reshape(1, -1)
    evaluator = Evaluator(config or EvalConfig(), n_threads=1)
    try:
        out = evaluator.run(theta, seed, keep_qpos=True)
    finally:
        evaluator.close()
    cfg = evaluator.config
    time0 = cfg.settle if start is None else start
    length = float(theta[0, 10]) if span is None else span
    times = time0 + np.linspace(0.0, length, n_frames, endpoint=False)
    steps = np.clip(np.round(times / cfg.timestep).astype(int), 0, cfg.n_steps - 1)
    assert out.qpos is not None  # run(keep_qpos=True) keeps it
    return render_qpos(evaluator.model, out.qpos[0, steps], width, height)


def filmstrip_png(
    thetas: list, labels: list[str], evaluation: EvalConfig, seed: int, n_frames: int, width: int, height: int
) -> bytes:
    """One row of frames per gait (a noiseless traversal, one gait cycle from the timed walk's start) as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from pglab.gait.evaluate import Evaluator

    clean = EvalConfig.noiseless(
        **{key: getattr(evaluation, key) for key in ("duration", "settle", "ramp", "timestep")}
    )
    evaluator = Evaluator(clean, n_threads=1)
    try:
        qpos = evaluator.run(np.asarray(thetas), seed, keep_qpos=True).qpos
    finally:
        evaluator.close()
    assert qpos is not None  # run(keep_qpos=True) keeps it
    frames = []
    for q, theta in zip(qpos, thetas):  # render.filmstrip's frame times, for all rows in one GL context
        times = clean.settle + np.linspace(0.0, theta[10], n_frames, endpoint=False)
        frames.append(q[np.clip(np.round(times / clean.timestep).astype(int), 0, clean.n_steps - 1)])
    images = render_qpos(evaluator.model, np.concatenate(frames), width, height)
    rows = np.split(images, len(thetas))
    rows = [np.concatenate(list(row), axis=1) for row in rows]
    strip_height, strip_width = rows[0].shape[:2]
    fig, axes = plt.subplots(
        len(rows), 1, figsize=(strip_width / 100, len(rows) * (strip_height / 100 + 0.35)), dpi=100, squeeze=False
    )
    for ax, img, label in zip(axes[:, 0], rows, labels):
        ax.imshow(img)
        ax.set_title(label, fontsize=max(8.0, strip_width / 90))  # legible once the strip is scaled to the page width
        ax.axis("off")
    fig.tight_layout(pad=0.2)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", metadata={"Software": None})
    plt.close(fig)
    return buf.getvalue()
