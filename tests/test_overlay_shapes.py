"""Overlays are typed (Shape) and drawn by one function; a feature's markers are declared by its Params."""
import numpy as np
import pytest

from medvs.feature.base import MarkerParams, MarkersParams
from medvs.figures.views import MEASURED_BGR, TARGET_BGR, Shape, draw_shape
from medvs.phantom import load_phantom


def _drawn(kind, px):
    img = np.zeros((40, 40, 3), np.uint8)
    draw_shape(img, kind, np.array(px, float), MEASURED_BGR)
    return np.any(img > 0, axis=-1), img


def test_points_are_crosses_at_each_point():
    lit, _ = _drawn(Shape.POINTS, [[10, 10], [30, 20]])
    assert lit[10, 10] and lit[20, 30] and lit[10, 13] and lit[13, 10]   # centre and arms
    assert not lit[20, 20]


def test_a_polygon_is_closed_and_a_polyline_is_not():
    corners = [[5, 5], [30, 5], [30, 30]]
    closed, _ = _drawn(Shape.POLYGON, corners)
    opened, _ = _drawn(Shape.POLYLINE, corners)
    assert closed[17, 17] and not opened[17, 17]                         # the closing edge 30,30 → 5,5
    assert closed[5, 17] and opened[5, 17] and opened[17, 30]


def test_a_box_has_its_two_corners():
    lit, _ = _drawn(Shape.BOX, [[5, 8], [30, 20]])
    assert lit[8, 5] and lit[20, 30] and lit[8, 17] and not lit[14, 17]


def test_a_target_is_a_ring_of_its_radius_in_the_target_colour():
    lit, img = _drawn(Shape.TARGET, [[20, 20], [28, 20]])
    assert tuple(int(c) for c in img[20, 28]) == TARGET_BGR and not lit[20, 20]
    assert not np.all(img[lit] == MEASURED_BGR, axis=-1).any()


@pytest.mark.parametrize("kind", ["points", "polygon", None])
def test_a_kind_that_is_not_a_shape_is_an_error(kind):
    with pytest.raises(TypeError, match="Shape"):
        draw_shape(np.zeros((8, 8, 3), np.uint8), kind, np.zeros((1, 2)), MEASURED_BGR)


def test_a_features_markers_are_those_its_params_declare():
    from medvs.feature.camera.depth import DepthFeature
    from medvs.feature.camera.point import PointFeature
    from medvs.feature.camera.thetau import ThetaUFeature

    ph = load_phantom("planar_4dots")
    assert PointFeature(PointFeature.Params(markers=["P2", "P1"]), ph).markers() == ["P2", "P1"]
    assert DepthFeature(DepthFeature.Params(marker="P3"), ph).markers() == ["P3"]
    assert ThetaUFeature(ThetaUFeature.Params(), ph).markers() == []
    assert issubclass(PointFeature.Params, MarkersParams) and issubclass(DepthFeature.Params, MarkerParams)


def test_every_feature_entry_that_names_markers_declares_them():
    """A Params class with a markers or marker field is a MarkersParams or a MarkerParams, so that
    Feature.markers() gives them to the views (the 2D probe draws the sections of these meshes)."""
    from medvs import registry

    for e in registry.entries("feature"):
        fields = set(e.params.model_fields)
        if "markers" in fields:
            assert issubclass(e.params, MarkersParams), e.name
        if "marker" in fields:
            assert issubclass(e.params, MarkerParams), e.name
