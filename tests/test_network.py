"""Route geometry read from real netconvert networks."""
import numpy as np
import pytest

from sumo_platoon.sumo.prepare.network import build_network
from sumo_platoon.sumo.route.network import Network, NetworkError, route_geometry

from conftest import DATA


@pytest.fixture(scope="module")
def short_net(tmp_path_factory):
    out = tmp_path_factory.mktemp("net") / "short.net.xml"
    return Network.read(build_network(DATA / "short.nod.xml", DATA / "short.edg.xml", out))


def test_route_coordinate_runs_through_junctions(short_net):
    g = route_geometry(short_net, ["up", "zone", "down"], 0)
    assert g.edges == ["up", "zone", "down"]
    assert np.all(np.diff(g.start) > 0)
    assert np.allclose(g.end - g.start, [1500.0, 1500.0, 500.0])
    k, pos = g.locate([10.0, 1500.0 + (g.start[1] - g.end[0]) + 5.0, g.length])
    assert list(k) == [0, 1, 2]
    assert pos[0] == pytest.approx(10.0) and pos[1] == pytest.approx(5.0)


def test_unknown_edge(short_net):
    with pytest.raises(NetworkError, match="edge 'nowhere' is not in the network"):
        route_geometry(short_net, ["up", "nowhere"], 0)


def test_missing_lane(short_net):
    with pytest.raises(NetworkError, match="lane 2 does not exist"):
        route_geometry(short_net, ["up", "zone"], 2)


def test_route_not_connected(short_net):
    with pytest.raises(NetworkError, match="no connection from edge 'up' to edge 'down'"):
        route_geometry(short_net, ["up", "down"], 0)


def test_bad_network_file(tmp_path):
    bad = tmp_path / "bad.net.xml"
    bad.write_text("<net><edge id='a'")
    with pytest.raises(NetworkError, match="not a readable SUMO network"):
        Network.read(bad)
