"""One declaration of a pinhole camera's intrinsics (blocks/camera/_intrinsics.py):
Normalize, PoseFromPoints and PointTargetCamera take the same Param objects, so names,
defaults, bounds, units and docs cannot drift apart, and their default cameras are the
review's, vpCameraParameters(840, 840, W / 2, H / 2) at 640 x 480 (K written out here)."""
import numpy as np
import pytest

from servolink.blocks.camera._intrinsics import PINHOLE
from servolink.runtime.api.errors import GraphError
from servolink.runtime.api import registry
from servolink.runtime.api.testing import make_block

BLOCKS = ("Normalize", "PoseFromPoints", "PointTargetCamera")
K_REVIEW = np.array([[840.0, 0.0, 320.0], [0.0, 840.0, 240.0], [0.0, 0.0, 1.0]])


def camera(block):
    block.start()
    return {"Normalize": lambda: block._cam, "PoseFromPoints": lambda: block._camera,
            "PointTargetCamera": lambda: block.camera}[block.type_name]()


@pytest.mark.parametrize("name", BLOCKS)
def test_the_blocks_take_the_one_declaration(name):
    params = registry.get(name).params
    for key, decl in PINHOLE.items():
        assert params[key] is decl, (name, key)
        assert decl.name == key


def test_the_default_cameras_agree_and_are_the_reviews():
    for name in BLOCKS:
        cam = camera(make_block(name))
        assert np.array_equal(cam.K(), K_REVIEW), name
        assert cam.size == (640, 480) and not cam.distorted, name


def test_the_same_intrinsics_give_the_same_camera():
    given = dict(resolution=[800, 600], px=700.0, py=705.0, u0=401.5, v0=298.25)
    cams = [camera(make_block(name, **given)) for name in BLOCKS]
    K = np.array([[700.0, 0.0, 401.5], [0.0, 705.0, 298.25], [0.0, 0.0, 1.0]])
    for name, cam in zip(BLOCKS, cams):
        assert np.array_equal(cam.K(), K) and cam.size == (800, 600), name
    # py defaults to px, u0 and v0 to W / 2 and H / 2
    for name in BLOCKS:
        cam = camera(make_block(name, resolution=[320, 240], px=400.0))
        assert np.array_equal(cam.K(), [[400.0, 0, 160.0], [0, 400.0, 120.0], [0, 0, 1]])


@pytest.mark.parametrize("name", BLOCKS)
def test_out_of_range_intrinsics_name_the_parameter(name):
    for key, value in (("px", 0.0), ("py", -1.0), ("u0", 1e6), ("resolution", [4, 4])):
        with pytest.raises(GraphError) as exc:
            make_block(name, **{key: value})
        assert exc.value.param == key, (name, key)
