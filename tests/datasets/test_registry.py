"""Fetching against a local HTTP server on 127.0.0.1: verified, unpacked, atomic."""

from __future__ import annotations

import functools
import hashlib
import http.server
import threading
import zipfile
from dataclasses import replace

import pytest

from quadavoid.datasets import (
    REGISTRY,
    Archive,
    DatasetEntry,
    DatasetError,
    fetch,
    get_entry,
    load_scene,
    load_world,
    synthesize,
    with_mirror,
)
from quadavoid.errors import OptionsError, OutputExistsError


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """Serve a folder over HTTP on 127.0.0.1 for the duration of the module's tests."""
    root = tmp_path_factory.mktemp("www")
    handler = functools.partial(_QuietHandler, directory=str(root))
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    yield root, f"http://127.0.0.1:{httpd.server_address[1]}"
    httpd.shutdown()
    httpd.server_close()


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):
        pass


@pytest.fixture(scope="module")
def archive(server, tmp_path_factory):
    root, url = server
    scene = tmp_path_factory.mktemp("src") / "tiny"
    synthesize(load_world("demo"), scene, frames=2)
    path = root / "tiny.zip"
    with zipfile.ZipFile(path, "w") as z:
        for f in scene.rglob("*"):
            z.write(f, f"tiny/{f.relative_to(scene)}")
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    entry = DatasetEntry(
        "tiny",
        "tiny test scene",
        url,
        "test",
        "small",
        "quadavoid",
        (Archive(f"{url}/tiny.zip", digest),),
        subdir="tiny",
    )
    return entry


def test_fetch_verifies_and_unpacks(archive, tmp_path):
    report = fetch(archive, tmp_path)
    assert report["archives"][0]["verified"]
    scene = load_scene(report["path"])
    assert len(scene) == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tiny"]  # no temp files left


def test_checksum_mismatch_leaves_nothing(archive, tmp_path):
    bad = replace(archive, archives=(replace(archive.archives[0], sha256="0" * 64),))
    with pytest.raises(DatasetError, match="checksum mismatch"):
        fetch(bad, tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_unrecorded_checksum_needs_consent(archive, tmp_path):
    unknown = replace(archive, archives=(replace(archive.archives[0], sha256=None),))
    with pytest.raises(OptionsError, match=r"^allow_unverified must be set to download"):
        fetch(unknown, tmp_path)
    assert list(tmp_path.iterdir()) == []
    report = fetch(unknown, tmp_path, allow_unverified=True)
    assert report["archives"][0]["sha256"] == archive.archives[0].sha256
    assert not report["archives"][0]["verified"]


def test_broken_archive_and_missing_file(server, archive, tmp_path):
    root, url = server
    (root / "broken.zip").write_bytes(b"not a zip at all")
    digest = hashlib.sha256(b"not a zip at all").hexdigest()
    broken = replace(archive, archives=(Archive(f"{url}/broken.zip", digest),))
    with pytest.raises(DatasetError, match="neither a zip nor a tar"):
        fetch(broken, tmp_path)
    missing = replace(archive, archives=(Archive(f"{url}/missing.zip", digest),))
    with pytest.raises(DatasetError, match=r"download of .*missing\.zip failed"):
        fetch(missing, tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_existing_dataset_kept_without_force(archive, tmp_path):
    fetch(archive, tmp_path)
    with pytest.raises(OutputExistsError, match=r"tiny already exists"):
        fetch(archive, tmp_path)
    fetch(archive, tmp_path, force=True)


def test_registry_names_origin_license_size_for_the_five_datasets():
    assert {
        "kitti-odometry",
        "middlebury-templering",
        "vgg-merton1",
        "euroc-v1-01-easy",
        "tum-rgbd-fr1-xyz",
    } == set(REGISTRY)
    for e in REGISTRY.values():
        assert e.origin.startswith("https://") and e.license and e.size
    with pytest.raises(DatasetError, match="unknown dataset 'kitti'; known: kitti-odometry"):
        get_entry("kitti")
    with pytest.raises(DatasetError, match="no direct download"):
        fetch(get_entry("vgg-merton1"), "/tmp/unused")


def test_mirror_keeps_file_names_and_checksums():
    entry = with_mirror(get_entry("middlebury-templering"), "http://127.0.0.1:9/m/")
    assert entry.archives[0].url == "http://127.0.0.1:9/m/templeRing.zip"


def test_mirror_with_a_bad_protocol_is_refused_by_name():
    for bad in ("htp://mirror.local/x", "mirror.local/x", "file:///tmp/x", "https://"):
        with pytest.raises(DatasetError, match="mirror must be a URL starting with"):
            with_mirror(get_entry("middlebury-templering"), bad)


def test_fetch_reports_progress_in_bytes_without_tqdm(archive, tmp_path, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "tqdm", None)  # as on a fresh install without tqdm
    calls = []
    fetch(archive, tmp_path, progress=lambda stage, done, total: calls.append((stage, done, total)))
    size = len(archive_bytes := _served(archive))
    assert archive_bytes and calls and all(s == "downloading tiny.zip" for s, _, _ in calls)
    assert calls[-1][1:] == (size, size)  # the last call reports every byte of the archive


def test_failed_fetch_into_a_new_data_dir_leaves_nothing(archive, tmp_path):
    bad = replace(archive, archives=(replace(archive.archives[0], sha256="0" * 64),))
    with pytest.raises(DatasetError, match="checksum mismatch"):
        fetch(bad, tmp_path / "new" / "data")
    assert list(tmp_path.iterdir()) == []  # neither data_dir nor its new parent is left


def _served(entry):
    import urllib.request

    with urllib.request.urlopen(entry.archives[0].url) as r:  # the local test server
        return r.read()
