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
