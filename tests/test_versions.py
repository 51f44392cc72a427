"""files.installed_version (the versions of every result's provenance block) against
importlib.metadata.version, which it stands in for without importing it."""

from __future__ import annotations

import importlib.metadata as metadata
import sys
import zipfile

import pytest

from phsdesign import files


def _reference(name):
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


@pytest.mark.parametrize("name", [*files.PACKAGES, "PyYAML", "py-yaml", "Typer", "pip",
                                  "pytest", "no-such-distribution-xyz"])
def test_installed_version_is_importlib_metadatas(name):
    assert files.installed_version(name) == _reference(name)


def test_package_versions_are_importlib_metadatas():
    got = files.package_versions()
    assert got.pop("python") == ".".join(map(str, sys.version_info[:3]))
    assert got == {p: _reference(p) for p in files.PACKAGES}


def _dist(root, dirname, version, kind="dist-info"):
    d = root / f"{dirname}.{kind}"
    d.mkdir(parents=True)
    meta = "METADATA" if kind == "dist-info" else "PKG-INFO"
    (d / meta).write_text(f"Metadata-Version: 2.1\nName: {dirname.split('-')[0]}\n"
                          f"Version: {version}\n\nVersion: not-a-header\n")
    return d


def test_the_first_distribution_on_the_path_wins(tmp_path, monkeypatch):
    """A shadowing dist-info earlier on sys.path, names spelled in other ways, a missing
    METADATA and an egg-info: the same answer as importlib.metadata each time."""
    first, second = tmp_path / "a", tmp_path / "b"
    _dist(first, "Fake_Pkg-1.2.3", "1.2.3")
    _dist(second, "fake_pkg-9.9", "9.9")
    _dist(second, "only_second-0.5rc1", "0.5rc1")
    (first / "broken-1.0.dist-info").mkdir()  # no METADATA
    _dist(first, "eggy-2.0", "2.0", kind="egg-info")
    monkeypatch.setattr(sys, "path", [str(tmp_path / "missing"), str(first), str(second),
                                      *sys.path])
    for name in ("fake-pkg", "Fake.Pkg", "fake_pkg", "only-second", "eggy", "numpy",
                 "absent-xyz"):
        assert files.installed_version(name) == _reference(name), name
    assert files.installed_version("fake-pkg") == "1.2.3"
    # no version to read: None (the standard library's answer; the backport
    # importlib_metadata, when some import has installed its finder, raises instead)
    assert files.installed_version("broken") is None


def test_a_zip_on_the_path_is_left_to_importlib_metadata(tmp_path, monkeypatch):
    z = tmp_path / "dists.zip"
    with zipfile.ZipFile(z, "w") as f:
        f.writestr("zipped_pkg-3.1.dist-info/METADATA",
                   "Metadata-Version: 2.1\nName: zipped_pkg\nVersion: 3.1\n")
    monkeypatch.setattr(sys, "path", [str(z), *sys.path])
    assert files.installed_version("zipped-pkg") == _reference("zipped-pkg") == "3.1"
    assert files.installed_version("numpy") == _reference("numpy")


def test_the_installed_packages_need_no_importlib_metadata(monkeypatch):
    """What the stand-in is for (10 ms of every command's provenance block): the
    packages of this install are read from their dist-info, importlib.metadata unused.
    (phsdesign itself may be found first as the egg-info of an editable install in the
    working directory, which is on sys.path here: that is importlib.metadata's.)"""
    real = files._metadata_version
    # as in a command's process: no backport importlib_metadata finder, which an
    # earlier test in this process may have installed (then importlib.metadata answers)
    monkeypatch.setattr(sys, "meta_path", [f for f in sys.meta_path if not type(
        f).__module__.startswith("importlib_metadata")])

    def fail(name):
        if name == "phsdesign":
            return real(name)
        raise AssertionError(f"importlib.metadata asked for {name}")

    monkeypatch.setattr(files, "_metadata_version", fail)
    got = files.package_versions()
    assert all(got[p] for p in ("numpy", "scipy", "pyyaml", "typer", "matplotlib"))


def test_the_backports_finder_changes_no_answer(tmp_path, monkeypatch):
    """importlib_metadata (the backport) puts its own finder first on sys.meta_path when
    imported (some test dependencies import it): then importlib.metadata answers."""
    backport = pytest.importorskip("importlib_metadata")
    finders = [f for f in sys.meta_path if type(f).__module__.startswith(
        "importlib_metadata")] or [backport.MetadataPathFinder()]
    monkeypatch.setattr(sys, "meta_path", [*finders, *sys.meta_path])
    for name in files.PACKAGES:
        assert files.installed_version(name) == _reference(name), name


def test_an_unzipped_egg_on_the_path_is_left_to_importlib_metadata(tmp_path, monkeypatch):
    egg = tmp_path / "egged-1.0-py3.egg"
    (egg / "EGG-INFO").mkdir(parents=True)
    (egg / "EGG-INFO" / "PKG-INFO").write_text("Metadata-Version: 1.1\nName: egged\n"
                                               "Version: 1.0\n")
    later = tmp_path / "later"
    _dist(later, "egged-2.0", "2.0")
    monkeypatch.setattr(sys, "path", [str(egg), str(later), *sys.path])
    assert files.installed_version("egged") == _reference("egged") == "1.0"


def test_a_distribution_finder_before_the_path_is_asked_first(monkeypatch):
    """A finder of distributions on sys.meta_path (a zipapp's, a vendoring shim's) is
    what importlib.metadata asks first: so is it here."""
    class Bundled(metadata.Distribution):
        def read_text(self, filename):
            if filename == "METADATA":
                return "Metadata-Version: 2.1\nName: numpy\nVersion: 0.0+bundled\n"
            return None

        def locate_file(self, path):
            return path

    class Finder(metadata.DistributionFinder):
        def find_spec(self, *args, **kwargs):
            return None

        def find_distributions(self, context=metadata.DistributionFinder.Context()):
            return iter([Bundled()] if context.name == "numpy" else [])

    monkeypatch.setattr(sys, "meta_path", [Finder(), *sys.meta_path])
    assert files.installed_version("numpy") == _reference("numpy") == "0.0+bundled"
