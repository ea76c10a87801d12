"""Render the picture of the MMS robot in ``models/mms/README.md`` with MuJoCo's offscreen renderer.

Run it again after any change to how the model looks, and commit the PNG (CI does not render)::

    .venv/bin/python tools/render_model.py            # writes models/mms/mms.png
    .venv/bin/python tools/render_model.py --out /tmp/mms.png --width 1600 --height 1200

The robot stands at its keyframe ``home`` in the default scene (``models/mms/scene.xml``: floor,
light, skybox), seen from the front left. Only what a viewer shows by default is drawn: the
visual geoms (groups 0-2), not the collision geoms (group 3) or the sites.

Rendering needs an OpenGL context without a display. The script sets ``MUJOCO_GL=egl`` unless
the environment sets it: EGL with Mesa's software rasteriser (llvmpipe) works on a machine with no
GPU. On Debian or Ubuntu that is ``apt-get install libegl1 libgl1-mesa-dri`` (``libegl1`` pulls
in Mesa's EGL, ``libegl-mesa0``; ``libgl1-mesa-dri`` holds llvmpipe). The alternative is
``MUJOCO_GL=osmesa`` with ``apt-get install libosmesa6``.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported: it picks the GL backend

import matplotlib.image
import mujoco
import numpy as np

from ssmr_mj.errors import ModelError
from ssmr_mj.model import RobotIds, home_data, load_model
from ssmr_mj.paths import default_scene, models_dir

#: The camera: it looks at the chassis origin raised by LOOKAT_DZ [m], from DISTANCE [m] away, at
#: AZIMUTH [deg] (MuJoCo's convention: the camera looks along (cos, sin) of it in the world's
#: x-y plane; -135 looks from the front left of the robot, which faces +x) and ELEVATION [deg]
#: (negative: from above).
AZIMUTH = -135.0
ELEVATION = -28.0
DISTANCE = 0.62
LOOKAT_DZ = -0.02
#: What each offscreen backend needs on Debian or Ubuntu.
_PACKAGES = {
    "egl": "apt-get install libegl1 libgl1-mesa-dri",
    "osmesa": "apt-get install libosmesa6",
}
#: Supersampling: render at this many times the size and average down (smooth edges).
SUPERSAMPLE = 2


def render(scene: Path, width: int, height: int) -> np.ndarray:
    """The picture [uint8, (height, width, 3)] of the robot at ``home`` in ``scene``.

    Raises:
        ModelError: the scene does not load (see ``ssmr_mj.model.load_model``).
        RuntimeError: no offscreen OpenGL context (message names MUJOCO_GL and the packages).
    """
    model = load_model(scene)
    ids = RobotIds.resolve(model)
    data = home_data(model, ids)
    w, h = width * SUPERSAMPLE, height * SUPERSAMPLE
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, w)
    model.vis.global_.offheight = max(model.vis.global_.offheight, h)
    model.vis.quality.shadowsize = 8192  # sharp shadows at this size

    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.lookat[:] = data.xpos[ids.chassis] + np.array([0.0, 0.0, LOOKAT_DZ])
    camera.distance = DISTANCE
    camera.azimuth = AZIMUTH
    camera.elevation = ELEVATION

    try:
        renderer = mujoco.Renderer(model, height=h, width=w)
    except Exception as exc:  # the GL backends raise several types
        gl = os.environ.get("MUJOCO_GL", "")
        hint = _PACKAGES.get(gl, "MUJOCO_GL=egl or MUJOCO_GL=osmesa")
        raise RuntimeError(
            f"no offscreen OpenGL context with MUJOCO_GL={gl}: {' '.join(str(exc).split())} "
            f"(needs {hint})"
        ) from None
    with renderer:
        renderer.update_scene(data, camera=camera)
        big = renderer.render()
    small = big.reshape(height, SUPERSAMPLE, width, SUPERSAMPLE, 3).mean(axis=(1, 3))
    return np.round(small).astype(np.uint8)


def main(argv: list[str] | None = None) -> int:
    """Command line: render and write the PNG; a one-line error and exit code 1 on failure."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", type=Path, default=default_scene(), help="scene MJCF")
    ap.add_argument("--out", type=Path, default=models_dir() / "mms" / "mms.png", help="PNG file")
    ap.add_argument("--width", type=int, default=960, help="picture width [px]")
    ap.add_argument("--height", type=int, default=720, help="picture height [px]")
    args = ap.parse_args(argv)
    if args.width < 16 or args.height < 16:
        ap.error(f"--width and --height must be at least 16 px, got {args.width} x {args.height}")
    try:
        image = render(args.scene, args.width, args.height)
    except (ModelError, RuntimeError) as exc:
        print(f"render_model: {exc}", file=sys.stderr)
        return 1
    matplotlib.image.imsave(args.out, image)
    print(f"wrote {args.out} ({args.width} x {args.height} px)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
