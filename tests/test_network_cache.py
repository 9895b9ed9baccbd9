"""The network cache: a network built once from the same plain files, options and netconvert is kept and taken
again (real netconvert, real SUMO loading what was kept)."""
import shutil
import subprocess
import xml.etree.ElementTree as ET

import pytest

from sumo_platoon.sumo.prepare.network import build_network, network_cache, sumo_binary

from conftest import DATA

KEPT = b"kept by sumo-platoon"


def body(path):
    data = path.read_bytes()
    return data[data.index(b"<net "):]


@pytest.fixture
def plain(tmp_path):
    """A copy of the short road's plain files, and an empty cache folder set for this test."""
    for name in ("short.nod.xml", "short.edg.xml"):
        shutil.copy(DATA / name, tmp_path / name)
    return tmp_path / "short.nod.xml", tmp_path / "short.edg.xml"


@pytest.fixture
def cache(tmp_path, monkeypatch):
    folder = tmp_path / "cache"
    monkeypatch.setenv("SUMO_PLATOON_CACHE", str(folder))
    return folder


def test_a_second_build_of_the_same_files_is_the_kept_network(plain, cache, tmp_path):
    first = build_network(*plain, tmp_path / "first.net.xml")
    assert KEPT not in first.read_bytes() and len(list(cache.glob("*.net.xml"))) == 1
    second = build_network(*plain, tmp_path / "second.net.xml")
    assert KEPT in second.read_bytes() and str(plain[1]).encode() in second.read_bytes()
    assert body(second) == body(first)
    ET.parse(second)   # its header is a well-formed comment
    done = subprocess.run([sumo_binary("sumo"), "--net-file", str(second), "--end", "1", "--no-step-log"],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


def test_changed_files_or_options_build_again(plain, cache, tmp_path):
    build_network(*plain, tmp_path / "a.net.xml")
    nodes, edges = plain
    edges.write_text(edges.read_text().replace('speed="10', 'speed="9'))
    changed = build_network(nodes, edges, tmp_path / "b.net.xml")
    assert KEPT not in changed.read_bytes() and b'speed="9' in body(changed)
    other = build_network(nodes, edges, tmp_path / "c.net.xml", ["--precision", "3"])
    assert KEPT not in other.read_bytes()
    assert len(list(cache.glob("*.net.xml"))) == 3


def test_off_keeps_nothing(plain, tmp_path, monkeypatch):
    monkeypatch.setenv("SUMO_PLATOON_CACHE", "off")
    assert network_cache() is None
    for name in ("a", "b"):
        assert KEPT not in build_network(*plain, tmp_path / f"{name}.net.xml").read_bytes()


def test_the_default_is_the_users_cache_folder(monkeypatch, tmp_path):
    monkeypatch.delenv("SUMO_PLATOON_CACHE")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert network_cache() == tmp_path / "sumo-platoon" / "networks"


def test_a_damaged_kept_network_is_built_again(plain, cache, tmp_path):
    first = build_network(*plain, tmp_path / "first.net.xml")
    kept = next(cache.glob("*.net.xml"))
    kept.write_bytes(kept.read_bytes()[: kept.stat().st_size // 2])
    again = build_network(*plain, tmp_path / "again.net.xml")
    assert KEPT not in again.read_bytes() and body(again) == body(first)
    assert kept.read_bytes() == body(first)   # kept whole again


def test_a_cache_that_cannot_be_written_is_no_cache(plain, tmp_path, monkeypatch):
    blocked = tmp_path / "blocked"
    blocked.write_text("a file where the cache folder would be\n")
    monkeypatch.setenv("SUMO_PLATOON_CACHE", str(blocked / "networks"))
    for name in ("a", "b"):
        assert KEPT not in build_network(*plain, tmp_path / f"{name}.net.xml").read_bytes()


def test_a_path_with_two_dashes_leaves_the_header_well_formed(cache, tmp_path):
    folder = tmp_path / "a--b"
    folder.mkdir()
    for name in ("short.nod.xml", "short.edg.xml"):
        shutil.copy(DATA / name, folder / name)
    build_network(folder / "short.nod.xml", folder / "short.edg.xml", folder / "a.net.xml")
    second = build_network(folder / "short.nod.xml", folder / "short.edg.xml", folder / "b.net.xml")
    assert KEPT in second.read_bytes()
    ET.parse(second)


def test_a_file_that_cannot_be_read_is_netconverts_error_to_name(plain, cache, tmp_path):
    from sumo_platoon.sumo.route.network import NetworkError

    with pytest.raises(NetworkError, match="netconvert failed on"):
        build_network(tmp_path / "missing.nod.xml", plain[1], tmp_path / "a.net.xml")
    assert not (tmp_path / "a.net.xml").exists() and not list(cache.glob("*.net.xml"))


def test_no_home_folder_is_no_cache(monkeypatch):
    monkeypatch.delenv("SUMO_PLATOON_CACHE")
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)

    def no_home():
        raise RuntimeError("Could not determine home directory.")

    monkeypatch.setattr("pathlib.Path.home", staticmethod(no_home))
    assert network_cache() is None


def test_beyond_its_limit_the_cache_drops_the_networks_used_longest_ago(plain, cache, tmp_path, monkeypatch):
    import os

    nodes, edges = plain
    original = edges.read_text()

    def build(speed):
        edges.write_text(original.replace('speed="10"', f'speed="{speed}"'))
        return build_network(nodes, edges, tmp_path / f"{speed}.net.xml")

    kept = {}
    for speed in ("9", "8", "7"):
        before = set(cache.glob("*.net.xml"))
        build(speed)
        (kept[speed],) = set(cache.glob("*.net.xml")) - before
    for k, speed in enumerate(("8", "9", "7")):   # "8" used longest ago, then "9"
        os.utime(kept[speed], ns=(10**18 + k, 10**18 + k))
    assert KEPT in build("8").read_bytes()   # taken: used now, so "9" is the oldest
    assert kept["8"].stat().st_mtime_ns > 10**18 + 2
    size = kept["9"].stat().st_size
    monkeypatch.setattr("sumo_platoon.sumo.prepare.network.CACHE_LIMIT", 3 * size + size // 2)
    build("6")   # a fourth kept: the one used longest ago goes
    assert not kept["9"].exists() and kept["8"].exists() and kept["7"].exists()
    assert len(list(cache.glob("*.net.xml"))) == 3
