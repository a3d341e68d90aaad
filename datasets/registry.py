"""Known public datasets and a verified, atomic fetch.

Each entry names the dataset's public origin, its license as the origin states it, and the
archives to download. An archive is fetched with pooch and checked against its recorded SHA-256
before it is unpacked into a temporary folder that is renamed into place only when complete:
a checksum mismatch or a broken archive leaves nothing behind.

Checksums are recorded only where they were measured. Where an archive's checksum is not yet
recorded (``sha256 = None``), ``fetch`` refuses unless the caller accepts an unverified download
(``allow_unverified=True``); it then reports the SHA-256 it computed, so it can be recorded.
"""

from __future__ import annotations

import contextlib
import os
import tarfile
import tempfile
import zipfile
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from quadavoid.datasets.layout import sha256_of
from quadavoid.datasets.scene import DatasetError
from quadavoid.errors import OptionsError
from quadavoid.fileio import staged_dir
from quadavoid.progress import ProgressFn


@dataclass(frozen=True)
class Archive:
    url: str
    sha256: str | None  # None: not yet measured
    size_bytes: int | None = None


@dataclass(frozen=True)
class DatasetEntry:
    name: str
    title: str
    origin: str  # the public page that documents and serves the data
    license: str  # as the origin states it
    size: str  # human-readable download size, as the origin gives it
    format: str  # the reader that loads it (datasets.READERS)
    archives: tuple[Archive, ...]  # empty: no direct download; get it from the origin page
    subdir: str = ""  # folder inside the unpacked archives that holds the scene
    notes: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "title": self.title,
            "origin": self.origin,
            "license": self.license,
            "size": self.size,
            "format": self.format,
            "archives": [a.url for a in self.archives],
            "checksums_recorded": all(a.sha256 for a in self.archives) and bool(self.archives),
            "notes": self.notes,
        }


REGISTRY: dict[str, DatasetEntry] = {
    e.name: e
    for e in (
        DatasetEntry(
            name="kitti-odometry",
            title="KITTI visual odometry benchmark (grayscale, 22 sequences)",
            origin="https://www.cvlibs.net/datasets/kitti/eval_odometry.php",
            license="CC BY-NC-SA 3.0",
            size="22 GB (grayscale images)",
            format="kitti",
            archives=(
                Archive(
                    "https://s3.eu-central-1.amazonaws.com/avg-kitti/data_odometry_gray.zip", None
                ),
                Archive(
                    "https://s3.eu-central-1.amazonaws.com/avg-kitti/data_odometry_poses.zip", None
                ),
            ),
            notes="the origin asks for registration before download",
        ),
        DatasetEntry(
            name="middlebury-templering",
            title="Middlebury multi-view stereo: templeRing (47 views)",
            origin="https://vision.middlebury.edu/mview/data/",
            license="free for research use (origin page); cite Seitz et al., CVPR 2006",
            size="about 12 MB",
            format="middlebury",
            archives=(
                Archive("https://vision.middlebury.edu/mview/data/data/templeRing.zip", None),
            ),
            subdir="templeRing",
        ),
        DatasetEntry(
            name="vgg-merton1",
            title="Oxford VGG multi-view data: Merton College I (3 views, P matrices, 3-D points)",
            origin="https://www.robots.ox.ac.uk/~vgg/data/mview/",
            license="not stated; offered publicly for research, cite VGG",
            size="about 1 MB",
            format="vgg",
            archives=(),
            notes="no single archive URL recorded: download from the origin page, then "
            "'quadavoid dataset import'",
        ),
        DatasetEntry(
            name="euroc-v1-01-easy",
            title="EuRoC MAV V1_01_easy (Vicon room 1), stereo + IMU",
            origin="https://projects.asl.ethz.ch/datasets/doku.php?id=kmavvisualinertialdatasets",
            license="as stated by ASL/ETH Zurich on the origin page; cite Burri et al., IJRR 2016",
            size="about 1.3 GB",
            format="euroc",
            archives=(
                Archive(
                    "http://robotics.ethz.ch/~asl-datasets/ijrr_euroc_mav_dataset/vicon_room1/"
                    "V1_01_easy/V1_01_easy.zip",
                    None,
                ),
            ),
        ),
        DatasetEntry(
            name="tum-rgbd-fr1-xyz",
            title="TUM RGB-D fr1/xyz",
            origin="https://cvg.cit.tum.de/data/datasets/rgbd-dataset",
            license="CC BY 4.0",
            size="about 0.5 GB",
            format="folder",
            archives=(
                Archive(
                    "https://cvg.cit.tum.de/rgbd/dataset/freiburg1/rgbd_dataset_freiburg1_xyz.tgz",
                    None,
                ),
            ),
            subdir="rgbd_dataset_freiburg1_xyz/rgb",
            notes="no reader for TUM's own pose format yet: loads as an image folder with a "
            "camera file",
        ),
    )
}


def get_entry(name: str) -> DatasetEntry:
    if name not in REGISTRY:
        raise DatasetError(f"unknown dataset {name!r}; known: {', '.join(REGISTRY)}")
    return REGISTRY[name]


MIRROR_SCHEMES = ("http", "https", "ftp", "sftp")  # the protocols pooch downloads from


def with_mirror(entry: DatasetEntry, base_url: str) -> DatasetEntry:
    """The same entry served from another base URL (same file names, same checksums)."""
    scheme, sep, rest = base_url.partition("://")
    if not sep or scheme.lower() not in MIRROR_SCHEMES or not rest.strip("/"):
        raise DatasetError(
            f"mirror must be a URL starting with one of "
            f"{', '.join(s + '://' for s in MIRROR_SCHEMES)}, got {base_url!r}"
        )
    base = base_url.rstrip("/")
    archives = tuple(replace(a, url=f"{base}/{a.url.rsplit('/', 1)[-1]}") for a in entry.archives)
    return replace(entry, archives=archives)


class _DownloadProgress:
    """The tqdm-like object pooch's downloaders drive (``total``, ``update``, ``reset``,
    ``close``), turned into ``progress(stage, bytes_done, bytes_total)`` calls: no tqdm needed."""

    def __init__(self, progress: ProgressFn, stage: str) -> None:
        self.progress = progress
        self.stage = stage
        self.total = 0
        self.n = 0

    def update(self, n: int) -> None:
        self.n += int(n)
        self.progress(self.stage, self.n, int(self.total or 0))

    def reset(self) -> None:
        self.n = 0

    def close(self) -> None:
        pass


def _unpack(archive: Path, into: Path) -> None:
    """Unpack a zip or tar archive, refusing members that would land outside ``into``."""
    into = into.resolve()
    try:
        if zipfile.is_zipfile(archive):
            with zipfile.ZipFile(archive) as z:
                for member in z.namelist():
                    if not (into / member).resolve().is_relative_to(into):
                        raise DatasetError(f"{archive.name}: member {member!r} escapes the archive")
                z.extractall(into)
        elif tarfile.is_tarfile(archive):
            with tarfile.open(archive) as t:
                t.extractall(into, filter="data")  # the "data" filter rejects escaping members
        else:
            raise DatasetError(f"{archive.name} is neither a zip nor a tar archive")
    except (zipfile.BadZipFile, tarfile.TarError, OSError) as exc:
        raise DatasetError(f"cannot unpack {archive.name}: {exc}") from exc


def fetch(
    entry: DatasetEntry,
    data_dir: str | os.PathLike[str],
    *,
    allow_unverified: bool = False,
    force: bool = False,
    progress: ProgressFn | None = None,
) -> dict[str, Any]:
    """Download, verify and unpack ``entry`` into ``data_dir/entry.name``.

    ``progress`` receives ("downloading NAME", bytes done, bytes total) per archive.
    Returns ``{name, path, format, archives: [{url, sha256, verified}]}``.
    Raises OptionsError (field ``allow_unverified``) for an unrecorded checksum without
    ``allow_unverified``; DatasetError for no direct download, a download failure or checksum
    mismatch, or a broken archive. A failure leaves nothing behind (not even ``data_dir`` or
    its parents if they did not exist).
    """
    import pooch  # imported here: only fetching needs it
    import requests  # pooch's HTTP client

    if not entry.archives:
        raise DatasetError(f"{entry.name} has no direct download: {entry.notes or entry.origin}")
    missing = [a.url for a in entry.archives if not a.sha256]
    if missing and not allow_unverified:
        raise OptionsError(
            "allow_unverified",
            f"must be set to download {', '.join(missing)}: no checksum is recorded for it "
            "(the SHA-256 computed on download is reported, so that it can be recorded)",
        )
    pooch.get_logger().setLevel("WARNING")  # no "Downloading ..." lines on the user's stderr
    root = Path(data_dir)
    if root.exists() and not root.is_dir():
        raise DatasetError(f"data_dir {root} exists and is not a folder")
    target = root / entry.name
    created = [p for p in (root, *root.parents) if not p.exists()]  # ours to remove on failure
    report = []
    try:
        with (
            staged_dir(target, force=force) as tmp,
            tempfile.TemporaryDirectory(prefix=f".{entry.name}.download-", dir=tmp.parent) as dl,
        ):
            for archive in entry.archives:
                fname = archive.url.rsplit("/", 1)[-1]
                known = None if archive.sha256 is None else f"sha256:{archive.sha256}"
                bar = (
                    None
                    if progress is None
                    else _DownloadProgress(progress, f"downloading {fname}")
                )
                try:
                    path = Path(
                        pooch.retrieve(archive.url, known, fname=fname, path=dl, progressbar=bar)
                    )
                except ValueError as exc:
                    if "hash" in str(exc).lower():  # pooch's "... does not match the known hash"
                        raise DatasetError(f"checksum mismatch for {archive.url}: {exc}") from exc
                    raise DatasetError(f"download of {archive.url} failed: {exc}") from exc
                except (OSError, requests.RequestException) as exc:
                    raise DatasetError(f"download of {archive.url} failed: {exc}") from exc
                digest = sha256_of(path)
                _unpack(path, tmp)
                report.append(
                    {"url": archive.url, "sha256": digest, "verified": archive.sha256 is not None}
                )
            if entry.subdir and not (tmp / entry.subdir).is_dir():
                raise DatasetError(f"{entry.name}: the archives do not contain {entry.subdir}/")
    except BaseException:
        for folder in created:  # deepest first; rmdir only removes a folder still empty
            with contextlib.suppress(OSError):
                folder.rmdir()
        raise
    scene_path = target / entry.subdir if entry.subdir else target
    return {"name": entry.name, "path": str(scene_path), "format": entry.format, "archives": report}
