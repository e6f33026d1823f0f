"""Artifact writing is atomic; readers check format, kind and schema version."""

from __future__ import annotations

import numpy as np
import pytest

from mricath_cli.artifacts import ArtifactWriter, Provenance, atomic_path, open_artifact
from mricath_cli.errors import ArtifactError


def test_interrupted_writes_leave_nothing(tmp_path):
    out = tmp_path / "a.h5"
    with pytest.raises(RuntimeError):
        with ArtifactWriter(out, "shape_set", Provenance("test")) as w:
            w.dataset("x", np.arange(3), "mm", "x")
            raise RuntimeError("interrupted")
    side = tmp_path / "b.csv"
    with pytest.raises(RuntimeError):
        with atomic_path(side) as tmp:
            tmp.write_text("half")
            raise RuntimeError("interrupted")
    assert list(tmp_path.iterdir()) == []


def test_roundtrip_and_kind_check(tmp_path):
    out = tmp_path / "a.h5"
    with ArtifactWriter(out, "params", Provenance("test", "k: 1\n", "", {"in.yaml": "0" * 64})) as w:
        w.dataset("x", np.arange(3.0), "mm", "x")
    with open_artifact(out, "params") as art:
        assert art.array("x", ndim=1).tolist() == [0.0, 1.0, 2.0]
        assert art.attr("config_text") == "k: 1\n" and art.inputs == {"in.yaml": "0" * 64}
        with pytest.raises(ArtifactError, match="expected 2-D"):
            art.array("x", ndim=2)
        with pytest.raises(ArtifactError, match="dataset missing"):
            art.array("y")
    with pytest.raises(ArtifactError, match="expected 'shape_set'"):
        open_artifact(out, "shape_set")


def test_text_is_stored_as_utf8_and_coordinates_are_dimension_scales(tmp_path):
    import h5py

    p = tmp_path / "t.h5"
    with ArtifactWriter(p, "compare", Provenance("test")) as w:
        w.dataset("names", np.array(["3R", "θ-model"], dtype=object))
        w.dataset("raw", np.array([b"ab", "µ".encode()]))  # bytes are decoded, not stored as fixed-length ASCII
        w.dataset("v", np.array([1.0, 2.0]), "mm")
        w.dimension("models", np.array(["a", "b"], dtype=object), dims=("v",))
    with h5py.File(p) as f:
        for name in ("names", "raw", "models"):
            assert h5py.check_string_dtype(f[name].dtype).encoding == "utf-8" and f[name].dtype.kind == "O"
        assert list(f["names"].asstr()[()]) == ["3R", "θ-model"] and list(f["raw"].asstr()[()]) == ["ab", "µ"]
        assert f["models"].is_scale and f["v"].dims[0][0].name == "/models"
        assert isinstance(f.attrs["stage"], str)
    with open_artifact(p) as art:
        assert list(art.array("names")) == ["3R", "θ-model"]
