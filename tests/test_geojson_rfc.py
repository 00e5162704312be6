"""Every GeoJSON the commands write is RFC 7946: checked by python-geojson (a maintained validator) and the RFC."""

from __future__ import annotations

import json
from pathlib import Path

import geojson
import numpy as np
import pytest
import shapely

from planner.cli.main import main
from planner.io.geojson import DECIMALS, GEO_DECIMALS, collection
from planner.io.mapio import load_map

REPO = Path(__file__).resolve().parent.parent
WAREHOUSE = str(REPO / "maps" / "warehouse.yaml")
OPEN = str(REPO / "maps" / "open_field.yaml")


def _positions(coords):
    if coords and isinstance(coords[0], (int, float)):
        yield coords
    else:
        for c in coords:
            yield from _positions(c)


def check_rfc7946(path: Path, units: str = "m") -> dict:
    """Parse ``path`` and assert what RFC 7946 asks of it; return the document.

    ``units`` is what its ``coordinate_frame`` must say: ``m`` (map metres, no ``--geo-origin``) or ``deg``
    (WGS 84 longitude/latitude, with ``--geo-origin``).
    """
    text = path.read_text(encoding="utf-8")
    doc = json.loads(text)
    obj = geojson.loads(text)
    assert obj.is_valid, obj.errors()
    assert doc["type"] == "FeatureCollection"
    assert "properties" not in doc and "geometry" not in doc  # 7.1
    assert doc["coordinate_frame"]["units"] == units  # the file says what its coordinates are
    decimals = DECIMALS if units == "m" else GEO_DECIMALS  # 1 micrometre; 1e-8 deg, about a millimetre
    assert doc["provenance"]["versions"]["trailer-planner"] and doc["run_id"] == doc["provenance"]["run_id"]
    assert doc["features"]
    for f in doc["features"]:
        assert f["type"] == "Feature" and isinstance(f["properties"]["kind"], str)
        g = f["geometry"]
        for pos in _positions(g["coordinates"]):
            assert len(pos) == 2
            assert all(round(v, decimals) == v for v in pos)  # 11.2: no false precision
        if g["type"] in ("Polygon", "MultiPolygon"):
            polys = [g["coordinates"]] if g["type"] == "Polygon" else g["coordinates"]
            for rings in polys:
                assert shapely.LinearRing(rings[0]).is_ccw  # 3.1.6: exterior counter-clockwise
                assert all(not shapely.LinearRing(r).is_ccw for r in rings[1:])  # holes clockwise
    return doc


def test_a_collection_refuses_the_members_the_rfc_forbids():
    with pytest.raises(ValueError, match="7.1"):
        collection([], properties={"a": 1})


@pytest.mark.parametrize("command", ["plan", "verify", "follow", "turn-test", "template"])
def test_every_command_writes_rfc7946(command, tmp_path, capsys):
    out = tmp_path / f"{command}.geojson"
    if command in ("plan", "verify"):
        plan_json = tmp_path / "plan.json"
        code = main(["plan", "--map", WAREHOUSE, "--vehicle", "tugger-train", "--start", "18,5.3,0",
                     "--goal", "52,5.3,0", "--iterations", "300", "--time", "300", "--seed", "4",
                     "--out", str(plan_json)] + (["--geojson", str(out)] if command == "plan" else []))
        assert code == 0, capsys.readouterr()
        if command == "verify":
            code = main(["verify", "--map", WAREHOUSE, "--vehicle", "tugger-train", str(plan_json),
                         "--geojson", str(out)])
    elif command == "follow":
        line = tmp_path / "line.csv"
        line.write_text("x,y\n" + "\n".join(f"{x},{20.0 + 0.2 * x}" for x in np.arange(10.0, 60.0, 1.0)))
        code = main(["follow", "--map", OPEN, "--vehicle", "agv-cart", str(line), "--geojson", str(out)])
    elif command == "turn-test":
        code = main(["turn-test", "semitrailer", "--geojson", str(out)])
    else:
        code = main(["template", "tugger-train", "--angle", "90", "--radius", "6", "--geojson", str(out)])
    assert code in (0, 1), capsys.readouterr()  # a failed test still writes its picture of why
    doc = check_rfc7946(out)
    kinds = {f["properties"]["kind"] for f in doc["features"]}
    assert {"envelope", "track"} <= kinds
    if command == "follow":
        assert "drawn_line" in kinds
    if command == "template":
        assert {"corner_path", "wheel_path", "swept_width", "off_tracking"} <= kinds


def test_the_demos_envelopes_are_rfc7946(tmp_path, capsys):
    """The README's first command writes envelopes.geojson: the same rules (the demo's counts, as test_examples)."""
    code = main(["demo", "--out", str(tmp_path), "--iterations", "1000", "--max-expansions", "20000",
                 "--time", "300"])
    assert code == 0, capsys.readouterr()
    doc = check_rfc7946(tmp_path / "envelopes.geojson")
    kinds = {f["properties"]["kind"] for f in doc["features"]}
    assert {"envelope", "track", "start", "goal"} <= kinds
    assert doc["provenance"]["config"]["command"] == "demo" and doc["verification"]["passed"] is True
    # in the warehouse map's metres: every position inside the map's extent
    grid = load_map(tmp_path / "warehouse.yaml")
    (x0, y0), (x1, y1) = grid.origin[:2], (grid.origin[0] + grid.width_m, grid.origin[1] + grid.height_m)
    for f in doc["features"]:
        for x, y in _positions(f["geometry"]["coordinates"]):
            assert x0 - 1e-6 <= x <= x1 + 1e-6 and y0 - 1e-6 <= y <= y1 + 1e-6, (f["properties"]["kind"], x, y)


def test_the_readme_says_the_coordinates_are_map_metres_without_a_geo_origin():
    """A GIS reads GeoJSON as WGS 84: the README says in one sentence what the files hold, and links the guide."""
    text = " ".join((REPO / "README.md").read_text(encoding="utf-8").split())
    sentence = next((s for s in text.split(". ") if "--geo-origin" in s), "")
    assert "map frame's metres" in sentence and "WGS 84" in sentence, sentence
    assert "(docs/guide/geojson-dxf.md)" in sentence
    assert "map frame, not WGS 84" in " ".join((REPO / "docs" / "guide" / "geojson-dxf.md").read_text().split())


def _metres_from(origin_lat: float, origin_lon: float, lon: float, lat: float) -> float:
    from pyproj import Geod

    return Geod(ellps="WGS84").inv(origin_lon, origin_lat, lon, lat)[2]


@pytest.mark.parametrize("command", ["plan", "verify", "follow"])
def test_geo_origin_on_the_command_line_writes_wgs84(command, tmp_path, capsys):
    """``--geo-origin LAT,LON,HEADING_DEG`` on plan, verify and follow: WGS 84 longitude/latitude near the origin.

    Each position lies no farther from the origin than the map's own point lies from the map frame's origin (an
    azimuthal equidistant plane keeps distances from its centre), and the file says it is WGS 84.
    """
    lat0, lon0 = 48.1, 11.5
    out, plain = tmp_path / "geo.geojson", tmp_path / "plain.geojson"
    for target, extra in ((out, ["--geo-origin", f"{lat0},{lon0},30"]), (plain, [])):
        if command in ("plan", "verify"):
            plan_json = tmp_path / "plan.json"
            code = main(["plan", "--map", WAREHOUSE, "--vehicle", "tugger-train", "--start", "18,5.3,0",
                         "--goal", "52,5.3,0", "--iterations", "300", "--time", "300", "--seed", "4",
                         "--out", str(plan_json)] + (["--geojson", str(target), *extra] if command == "plan" else []))
            assert code == 0, capsys.readouterr()
            if command == "verify":
                code = main(["verify", "--map", WAREHOUSE, "--vehicle", "tugger-train", str(plan_json),
                             "--geojson", str(target), *extra])
        else:
            line = tmp_path / "line.csv"
            line.write_text("x,y\n" + "\n".join(f"{x},{20.0 + 0.2 * x}" for x in np.arange(10.0, 60.0, 1.0)))
            code = main(["follow", "--map", OPEN, "--vehicle", "agv-cart", str(line), "--geojson", str(target),
                         *extra])
        assert code == 0, capsys.readouterr()
    geo, metres = check_rfc7946(out, units="deg"), check_rfc7946(plain)
    assert geo["coordinate_frame"]["type"] == "wgs84"
    assert geo["coordinate_frame"]["origin"] == {"lat_deg": lat0, "lon_deg": lon0, "heading_deg": 30.0}
    assert geo["provenance"]["config"]["command"] == command
    assert [f["properties"]["kind"] for f in geo["features"]] == [f["properties"]["kind"] for f in metres["features"]]
    n = 0
    for g, m in zip(geo["features"], metres["features"]):
        for (lon, lat), (x, y) in zip(_positions(g["geometry"]["coordinates"]),
                                      _positions(m["geometry"]["coordinates"])):
            assert -180.0 <= lon <= 180.0 and -90.0 <= lat <= 90.0
            assert abs(lon - lon0) < 0.01 and abs(lat - lat0) < 0.01  # a site of some 100 m, not a continent
            # the distance from the origin is the map point's distance from the map frame's origin
            assert _metres_from(lat0, lon0, lon, lat) == pytest.approx(float(np.hypot(x, y)), abs=5e-3)
            n += 1
    assert n > 100


def test_georeferenced_coordinates_are_wgs84_at_the_right_distance_and_bearing(tmp_path):
    """A map point 100 m along the map's x axis lands 100 m from the origin on the bearing the heading gives."""
    from pyproj import Geod

    from planner.io.geojson import GeoOrigin, feature, georeferenced, line, point

    fc = collection([feature("track", line([[0.0, 0.0], [100.0, 0.0], [100.0, 50.0]])),
                     feature("start", point(0.0, 0.0))], run_id="r")
    geod = Geod(ellps="WGS84")
    for heading, bearing in ((0.0, 90.0), (90.0, 0.0), (30.0, 60.0)):
        geo = georeferenced(fc, GeoOrigin(48.1, 11.5, heading))
        assert geo["coordinate_frame"]["type"] == "wgs84" and geo["run_id"] == "r"
        (lon0, lat0), (lon1, lat1), (lon2, lat2) = geo["features"][0]["geometry"]["coordinates"]
        assert (lon0, lat0) == (11.5, 48.1) and geo["features"][1]["geometry"]["coordinates"] == [11.5, 48.1]
        azimuth, _, dist = geod.inv(lon0, lat0, lon1, lat1)
        # within what rounding to 1e-8 deg (about a millimetre) leaves
        assert dist == pytest.approx(100.0, abs=2e-3) and azimuth == pytest.approx(bearing, abs=2e-3)
        assert geod.inv(lon1, lat1, lon2, lat2)[2] == pytest.approx(50.0, abs=2e-3)
    path = tmp_path / "g.geojson"
    path.write_text(json.dumps(geo))
    assert geojson.loads(path.read_text()).is_valid


@pytest.mark.parametrize("bad", [(91.0, 0.0), (0.0, 181.0), (89.5, 0.0), (0.0, 0.0, float("nan"))])
def test_a_bad_geo_origin_names_its_field(bad):
    from planner.errors import ConfigError
    from planner.io.geojson import GeoOrigin

    with pytest.raises(ConfigError, match="geo_origin"):
        GeoOrigin(*bad)
